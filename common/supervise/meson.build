# The process supervisor of the service stack, for epsil up, epsil faults, the benchmarks and the
# integration tests: spawn (the services' command lines), readiness (ServiceStatus), arm, stop
# (SIGTERM, then SIGKILL), reap (spawn.c, stack.c); faults parsed and injected (faults.c); one
# `epsil up` run (up.c) and its report (report.c, report_fault.c); the network namespaces of a
# hosts layout (netns.c) and the delay queue of epsil-netdelay (delayq.c, which tools/netdelay.c
# links); the floors: the bare loop (floor.c) and the bare chain (bare_chain.c).
# report.c and report_fault.c read recordings through tools/recording.h: until that reader moves
# to common/io its code is in the tool library, which every program that reports links (epsil,
# test_up_report); the others (stack_test, netns_test, the supervisor's unit tests) use no part
# of this library that reads a recording.
supervise_srcs = files('spawn.c', 'stack.c', 'faults.c', 'up.c', 'report.c', 'report_fault.c', 'netns.c',
  'delayq.c', 'floor.c', 'bare_chain.c', 'verdict.c', 'runlock.c')
supervise_deps = [step_libs['vehicle-gateway'], step_libs['recorder'], analysis_dep, io_dep, edds_dep, core_dep, cjson_dep, m_dep]
supervise_lib = static_library('epsil_supervise', supervise_srcs, include_directories : top_inc,
  dependencies : supervise_deps)
supervise_dep = declare_dependency(link_with : supervise_lib, dependencies : supervise_deps)
