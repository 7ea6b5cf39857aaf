# Integration tests: real services over real DDS, a domain id per test (shell or C drivers).
# stack_test (C driver): `up` runs `epsil up` 5 s and checks its JSON; `kill-gateway` SIGKILLs
# vehicle-gateway mid-run and checks the controllers' safe ramp, the survivors and the re-arm.
# shm tests start iox-roudi themselves when none is running.
stack_test = executable('stack_test', 'stack_test.c',
  include_directories : top_inc,
  dependencies : [edds_dep, core_dep, cjson_dep, m_dep])

_svc_needed = ['rig-sim', 'rack-fusion', 'vehicle-gateway', 'shaper', 'actuator-controller']
_have_stack = true
_svc_deps = []
foreach n : _svc_needed
  if n in service_exes
    _svc_deps += service_exes[n]
  else
    _have_stack = false
  endif
endforeach
if 'recorder' in service_exes
  _svc_deps += service_exes['recorder']
endif

if _have_stack
  _svc_dir = meson.project_build_root() / 'services'
  foreach p : [['shm', '61'], ['net', '62']]
    test('stack-up-5s-' + p[0], stack_test,
      args : ['up', '--epsil', epsil_exe.full_path(), '--profile', p[0], '--domain', p[1], '--duration', '5'],
      depends : [epsil_exe] + _svc_deps,
      suite : 'integration', timeout : 120, is_parallel : false)
  endforeach
  foreach p : [['shm', '63'], ['net', '64']]
    test('stack-kill-gateway-' + p[0], stack_test,
      args : ['kill-gateway', '--services', _svc_dir, '--profile', p[0], '--domain', p[1]],
      depends : _svc_deps,
      suite : 'integration', timeout : 180, is_parallel : false)
  endforeach
endif

# security (pure DDS, helper H): the net-secure profile keeps unauthenticated, unpermitted and
# forged-CA participants from writing TieRodCommand/RunControl and from reading TieRodCommand,
# while the open topics stay readable without security. Makes its keys with make-security.sh.
test_security = executable('test_security', 'test_security.c',
  include_directories : top_inc,
  dependencies : [edds_dep, ddsc_dep, idl_dep, core_dep])
test('security', test_security,
  args : ['--script', meson.project_source_root() / 'scripts' / 'make-security.sh',
          '--deploy', meson.project_source_root() / 'deploy', '--domain', '71'],
  suite : 'integration', timeout : 120, is_parallel : false)
