# The process supervisor of the service stack: spawn (the services' command lines), readiness
# (ServiceStatus), arm, stop (SIGTERM, then SIGKILL), reap; the network namespaces of a hosts
# layout and the delay queue of epsil-netdelay (tools/netdelay.c links it); the bare loop and
# bare chain floors. Used by epsil up, epsil faults, the benches and the integration tests.
supervise_srcs = files('stack.c', 'netns.c', 'delayq.c', 'bare_chain.c')
supervise_deps = [edds_dep, core_dep, cjson_dep, m_dep]
supervise_lib = static_library('epsil_supervise', supervise_srcs, include_directories : top_inc,
  dependencies : supervise_deps)
supervise_dep = declare_dependency(link_with : supervise_lib, dependencies : supervise_deps)
