# DDS participant/QoS profiles, typed helpers, deadline/latency monitor. Add new sources here.
dds_candidates = ['profile.c', 'qos.c', 'monitor.c', 'endpoint.c', 'status.c', 'service.c']
dds_srcs = []
foreach f : dds_candidates
  if fs.exists(f)
    dds_srcs += f
  endif
endforeach
if dds_srcs.length() > 0
  edds_lib = static_library('epsil_dds', dds_srcs,
    include_directories : top_inc, dependencies : [core_dep, idl_dep, ddsc_dep])
  edds_dep = declare_dependency(link_with : edds_lib, dependencies : [core_dep, idl_dep, ddsc_dep])
else
  edds_dep = declare_dependency(dependencies : [core_dep, idl_dep, ddsc_dep])
endif
