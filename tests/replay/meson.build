# Replay tests: a recorded run fed back through the step functions.
