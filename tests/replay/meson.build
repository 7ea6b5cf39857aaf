# Replay tests: a recorded run fed back through the step functions.
# test_replay_chain: a recording generated offline by the step functions in lockstep through the
# recorder's HDF5 writer; every service replayed from the file must reproduce its outputs.
replay_tests = ['replay_chain']
foreach n : replay_tests
  t = executable('test_' + n, 'test_' + n + '.c', include_directories : top_inc,
    dependencies : [tools_dep, cmocka_dep])
  test(n, t, suite : 'replay', timeout : 300,
    env : ['EPSIL_SOURCE_ROOT=' + meson.project_source_root(), 'CMOCKA_MESSAGE_OUTPUT=STDOUT'])
endforeach
