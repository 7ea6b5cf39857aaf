# Integration tests: real services over real DDS, a domain id per test (shell or C drivers).
# stack_test (C driver): `up` runs `epsil up` 5 s and checks its JSON; `kill-gateway` SIGKILLs
# vehicle-gateway mid-run and checks the controllers' safe ramp, the survivors and the re-arm.
# shm tests start iox-roudi themselves when none is running.
stack_test = executable('stack_test', 'stack_test.c',
  include_directories : top_inc,
  dependencies : [supervise_dep, edds_dep, core_dep, cjson_dep, m_dep])

_svc_needed = ['rig-sim', 'rack-fusion', 'vehicle-gateway', 'shaper', 'actuator-controller', 'recorder']
_svc_deps = []
foreach n : _svc_needed
  _svc_deps += service_exes[n]
endforeach

_svc_dir = meson.project_build_root() / 'services'
foreach p : [['shm', '61'], ['net', '62']]
  test('stack-up-5s-' + p[0], stack_test,
    args : ['up', '--epsil', epsil_exe.full_path(), '--profile', p[0], '--domain', p[1], '--duration', '5'],
    depends : [epsil_exe] + _svc_deps,
    suite : 'integration', timeout : 120, is_parallel : false)
endforeach
# --cpu: the control services on one CPU (the last), the recorder elsewhere
test('stack-up-5s-shm-cpu', stack_test,
  args : ['up', '--epsil', epsil_exe.full_path(), '--profile', 'shm', '--domain', '68', '--duration', '5',
          '--cpu', 'last'],
  depends : [epsil_exe] + _svc_deps,
  suite : 'integration', timeout : 120, is_parallel : false)
# --compose: the six control services in one epsil-compose process (in-process hops); the
# same checks (every cycle recorded, 0 < hop <= age), and no service process but it and the
# recorder; net also with --floor (the bare loop's report: every input together within the
# worst)
foreach p : [['shm', '73', []], ['net', '74', ['--floor']]]
  test('stack-up-5s-compose-' + p[0], stack_test,
    args : ['up', '--epsil', epsil_exe.full_path(), '--profile', p[0], '--domain', p[1], '--duration', '5',
            '--compose'] + p[2],
    depends : [epsil_exe, service_exes['compose']] + _svc_deps,
    suite : 'integration', timeout : 120, is_parallel : false)
endforeach
# a live run (clock-paced, loaded machine) replays bit for bit: every service, rig-sim included,
# from the inputs its live steps used (the outputs' record, epsil_rig.idl INPUTS_*)
foreach p : [['net', '191', []], ['shm', '192', []], ['net', '193', ['--compose']]]
  test('replay-live-' + p[0] + (p[2].length() > 0 ? '-compose' : ''), find_program('bash'),
    args : [meson.current_source_dir() / 'test_replay_live.sh', epsil_exe.full_path(), p[0], p[1]] + p[2],
    depends : [epsil_exe, service_exes['compose']] + _svc_deps,
    suite : 'integration', timeout : 180, is_parallel : false)
endforeach
# epsil-compose alone: bad arguments refused, a failing service ends the process with its
# cause, SIGTERM stops every hosted service cleanly
test('compose-process', find_program('bash'),
  args : [meson.current_source_dir() / 'test_compose.sh', service_exes['compose'].full_path(), '76'],
  depends : [service_exes['compose']],
  suite : 'integration', timeout : 90, is_parallel : false)
foreach p : [['shm', '63'], ['net', '64']]
  test('stack-kill-gateway-' + p[0], stack_test,
    args : ['kill-gateway', '--services', _svc_dir, '--profile', p[0], '--domain', p[1]],
    depends : _svc_deps,
    # back in CI since the services block on arrivals instead of polling (8/8 passes with
    # two other agents building on this 2-core VM); the recorder runs with them
    suite : 'integration', timeout : 180, is_parallel : false)
endforeach
# the recovery when RouDi stops taking registrations after the kill (iceoryx #1546, about 1
# run in 16 of the test above): RouDi is stopped at the restart, the test must restart RouDi
# and every service and re-arm
test('stack-kill-gateway-shm-roudi-stuck', stack_test,
  args : ['kill-gateway', '--services', _svc_dir, '--profile', 'shm', '--domain', '65'],
  env : ['EPSIL_IT_STOP_ROUDI=1'], depends : _svc_deps,
  suite : 'integration', timeout : 180, is_parallel : false)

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

# the cycle executor (dds/service.h epsil_svc_run) in one process over real DDS: every cycle once
# and in order whatever order its inputs come in, complete cycles stepped on arrival (or on the
# service's thread with [dds] step_on_arrival = 0), a missing companion's cycle at its deadline
test_executor = executable('test_executor', 'test_executor.c',
  include_directories : top_inc,
  dependencies : [edds_dep, core_dep, dependency('threads')])
test('executor', test_executor, args : ['--domain', '72'],
  env : ['EPSIL_DEPLOY_DIR=' + (meson.project_source_root() / 'deploy')],
  suite : 'integration', timeout : 60, is_parallel : false)

# Cyclone's threads in a SCHED_FIFO service: all at its class and priority (tev included, docs/timing.md)
test_dds_threads = executable('test_dds_threads', 'test_dds_threads.c',
  include_directories : top_inc,
  dependencies : [edds_dep, core_dep])
test('dds-threads', test_dds_threads, args : ['--domain', '79'],
  env : ['EPSIL_DEPLOY_DIR=' + (meson.project_source_root() / 'deploy')],
  suite : 'integration', timeout : 30)

# same answer two ways (helper Q, issue item 9): the services with --lockstep over DDS, recorded
# and exported, against `epsil sim` on the same manoeuvre and seed, cycle by cycle (no tolerance).
# net always; shm too (it starts iox-roudi itself when none is running).
test_same_answer = executable('test_same_answer', 'test_same_answer.c',
  include_directories : top_inc,
  dependencies : [tools_dep])
foreach p : [['net', '66', ''], ['shm', '67', ''], ['net', '75', '--compose']]
  test('same-answer' + (p[0] == 'net' ? '' : '-shm') + (p[2] != '' ? '-compose' : ''), test_same_answer,
    args : ['--epsil', epsil_exe.full_path(), '--profile', p[0], '--domain', p[1]] + (p[2] != '' ? [p[2]] : []),
    env : ['EPSIL_SERVICES_DIR=' + (meson.project_build_root() / 'services')],
    depends : [epsil_exe, service_exes['compose']] + _svc_deps,
    suite : 'integration', timeout : 300, is_parallel : false)
endforeach

# three hosts in network namespaces (helper R): `epsil up --hosts deploy/hosts/three-hosts.ini`
# for 30 s (recording complete, misses counted, nothing left behind), then one run per fault
# class (netem loss on the vehicle host's link, SIGKILL / SIGSTOP / restart of vehicle-gateway):
# safe state, misses reported, gap recorded, recovery by re-arm. Needs root and iproute2 (skip).
netns_test = executable('netns_test', 'netns_test.c',
  include_directories : top_inc,
  dependencies : [supervise_dep, core_dep, cjson_dep, m_dep])
_hosts_ini = meson.project_source_root() / 'deploy' / 'hosts' / 'three-hosts.ini'
test('netns-three-hosts-30s', netns_test,
  args : ['layout', '--epsil', epsil_exe.full_path(), '--hosts', _hosts_ini, '--domain', '81', '--duration', '30'],
  depends : [epsil_exe] + _svc_deps,
  # in CI since the services block on arrivals and hand their inputs out in order: 0 samples
  # lost by seq in the recording at a moderate load (suite 'multihost' kept as a name for it)
  suite : ['integration', 'multihost'], timeout : 180, is_parallel : false)
# the same layout with --compose: one process per host (rig: rig-sim, rack-fusion, both
# controllers; vehicle: gateway, shaper), the recorder in the logging namespace
test('netns-three-hosts-30s-compose', netns_test,
  args : ['layout', '--epsil', epsil_exe.full_path(), '--hosts', _hosts_ini, '--domain', '88', '--duration', '30',
          '--compose'],
  depends : [epsil_exe, service_exes['compose']] + _svc_deps,
  suite : ['integration', 'multihost'], timeout : 180, is_parallel : false)
# the floor of the layout's round trip: the bare chain by UDP between the namespaces
test('netns-bench-floor-hosts', netns_test,
  args : ['floor', '--epsil', epsil_exe.full_path(), '--hosts', _hosts_ini, '--duration', '3'],
  depends : [epsil_exe],
  suite : ['integration', 'multihost'], timeout : 60, is_parallel : false)
# kill / stop / restart pass at any load seen here: in CI (suite integration); the netem tests
# stay in suite 'faults' only (by hand): 1 % loss keeps the controllers at 10 at a moderate
# load (6/6) but not with two other agents saturating both cores (load 9-11: 2 of 3 failed, the
# trip log names TieRodCommand and RackState stale for 51 cycles); netem delay runs on this
# kernel (no netem qdisc) through epsil-netdelay (NFQUEUE, tools/netdelay.c): 15 of 17 runs
# passed, the failures in the pre-fault check shared with the kill/stop tests
_netdelay = [netdelay_exe]
foreach f : [['netem-loss', 'netem:vehicle:loss=1', '10', '82', '25', 'faults-netem'],
             ['netem-delay', 'netem:vehicle:delay=2,jitter=1', '5', '86', '20', 'faults-netem'],
             ['kill-gateway', 'kill:vehicle-gateway', '2', '83', '20', 'integration'],
             ['stop-gateway', 'stop:vehicle-gateway', '2', '84', '20', 'integration'],
             ['restart-gateway', 'restart:vehicle-gateway', '0', '85', '20', 'integration'],
             # --compose: the vehicle host's gateway and shaper are one process, the fault hits both
             ['kill-gateway-compose', 'kill:vehicle-gateway', '2', '87', '20', 'integration', '--compose']]
  test('netns-fault-' + f[0], netns_test,
    args : ['fault', '--epsil', epsil_exe.full_path(), '--hosts', _hosts_ini, '--fault', f[1], '--for', f[2],
            '--domain', f[3], '--duration', f[4]] + (f.length() > 6 ? [f[6]] : []),
    depends : [epsil_exe, service_exes['compose']] + _svc_deps + _netdelay,
    suite : [f[5], 'faults'], timeout : 240, is_parallel : false)
endforeach

# outside DDS clients (docs/interop.md): a Fast DDS 2.9 subscriber built from idl/ joins a running
# net stack, plain and with the ROS 2 names; in its own folder (its generated C++ headers)
subdir('interop')
# one row per sample (issue: the shm recording held every ActuatorFeedback twice): `epsil up`
# 5 s per profile, then every topic's rows counted against its distinct (instance, seq) keys and
# the file's loss table (received = rows, 0 duplicates)
test_recording_rows = executable('test_recording_rows', 'test_recording_rows.c',
  include_directories : top_inc,
  dependencies : [io_dep, core_dep])
foreach p : [['shm', '77'], ['net', '78']]
  test('recording-rows-' + p[0], test_recording_rows,
    args : ['--epsil', epsil_exe.full_path(), '--profile', p[0], '--domain', p[1], '--duration', '5'],
    depends : [epsil_exe] + _svc_deps,
    suite : 'integration', timeout : 120, is_parallel : false)
endforeach
# one run per host and domain: a second `epsil up` 2 s into a first on the same domain is refused
# (exit 6) naming the first's pid, and the first runs undisturbed (its recording complete)
foreach p : [['shm', '91'], ['net', '92']]
  test('one-run-per-domain-' + p[0], find_program('bash'),
    args : [meson.current_source_dir() / 'test_one_run.sh', epsil_exe.full_path(), p[0], p[1]],
    depends : [epsil_exe] + _svc_deps,
    suite : 'integration', timeout : 120, is_parallel : false)
endforeach
# the live dashboard in a real browser (helper dash): `epsil dashboard` beside `epsil up --profile
# net`, headless Chromium loads the page; the drawn charts advance during the run, every sample
# the page drew is the recording's value of its cycle, the run's recording and plots are linked
# after it; the screenshot stays in the build dir (dashboard.png). Skips without chromium.
dashboard_check = executable('dashboard_check', 'dashboard_check.c',
  include_directories : top_inc,
  dependencies : [io_dep, cjson_dep])
test('dashboard-browser', python3,
  args : [meson.current_source_dir() / 'test_dashboard.py', '--epsil', epsil_exe.full_path(),
          '--checker', dashboard_check.full_path(), '--domain', '160', '--port', '18160',
          '--png', meson.current_build_dir() / 'dashboard.png'],
  depends : [epsil_exe, dashboard_check] + _svc_deps,
  suite : 'integration', timeout : 90, is_parallel : false)
