# Unit tests of pure functions (cmocka). Each test_NAME.c here becomes test 'NAME' in suite unit.
# Add a new test's NAME to one of the lists below.
lib_tests = ['core_params', 'core_histogram', 'core_rng', 'steering', 'eps', 'eps_bench', 'lugre', 'assist', 'tyre', 'vehicle',
  'kingpin', 'track', 'manoeuvre', 'driver', 'rig', 'actuator', 'bench', 'pid', 'fsm',
  'feedforward', 'shaper', 'rack_fusion', 'rig_sim', 'actctl', 'gateway', 'runfile', 'stats',
  'plot', 'analyze', 'monitor', 'recorder', 'fuzz']
# tests of the epsil tool's internals link the whole tool library
tool_tests = ['lockstep', 'late_commands', 'shaper_bench', 'diagnose', 'diagnose_actuator', 'diagnose_thesis', 'ident', 'metrics', 'recording', 'netns', 'delayq', 'bare_chain', 'svc_cmd']
lib_test_deps = tool_step_deps + [analysis_dep, sim_dep, io_dep, edds_dep, control_dep, model_dep, core_dep, idl_dep,
  sundials_dep, cmocka_dep]
test_env = ['EPSIL_SOURCE_ROOT=' + meson.project_source_root(), 'CMOCKA_MESSAGE_OUTPUT=STDOUT']
foreach n : lib_tests + tool_tests
  t = executable('test_' + n, 'test_' + n + '.c', include_directories : top_inc,
    dependencies : n in tool_tests ? [tools_dep, cmocka_dep] : lib_test_deps)
  test(n, t, suite : 'unit', timeout : 300, env : test_env)
endforeach
