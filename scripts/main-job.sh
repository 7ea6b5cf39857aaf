#!/usr/bin/env bash
# The main job: the bench as services over DDS on this host, a weave at 60 km/h for 20 s with the
# bare loop's floor beside it, each host's control services composed in one process (README.md,
# Deployment: why). Extra arguments go to epsil up (--run-dir, --json, --domain ...). Its exit
# status is the run's verdict (epsil up --help).
set -euo pipefail
cd "$(dirname "$0")/.."
exec build/tools/epsil up --profile shm --compose --manoeuvre weave60 --duration 20 --floor "$@"
