# DDS participant/QoS profiles, typed helpers, deadline/latency monitor, the service shell, the
# republishing of a recording (epsil replay --publish).
edds_lib = static_library('epsil_dds',
  'profile.c', 'qos.c', 'monitor.c', 'endpoint.c', 'status.c', 'service.c',
  'republish.c',
  include_directories : top_inc, dependencies : [core_dep, io_dep, idl_dep, ddsc_dep])
edds_dep = declare_dependency(link_with : edds_lib, dependencies : [core_dep, io_dep, idl_dep, ddsc_dep])
