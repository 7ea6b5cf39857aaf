# rig-sim: the pure step (rig-sim.c, linked by tools and tests) and its DDS main.
_lib = static_library('step_rig_sim', 'rig-sim.c',
  include_directories : top_inc, dependencies : svc_common_deps + [io_dep])
step_libs += { 'rig-sim' : declare_dependency(link_with : _lib, dependencies : svc_common_deps + [io_dep]) }
service_exes += { 'rig-sim' : executable('epsil-rig-sim', 'main.c',
  include_directories : top_inc, dependencies : [step_libs['rig-sim'], edds_dep, io_dep],
  install : true) }
