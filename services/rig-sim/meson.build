_step = 'rig-sim.c'
_extra = []
if fs.exists('rig-sim_extra.c')
  _extra += 'rig-sim_extra.c'
endif
if fs.exists(_step)
  _lib = static_library('step_' + 'rig-sim'.underscorify(), [_step] + _extra,
    include_directories : top_inc, dependencies : svc_common_deps + [io_dep])
  step_libs += { 'rig-sim' : declare_dependency(link_with : _lib, dependencies : svc_common_deps + [io_dep]) }
endif
if fs.exists('main.c') and 'rig-sim' in step_libs
  service_exes += { 'rig-sim' : executable('epsil-rig-sim', 'main.c',
    include_directories : top_inc, dependencies : [step_libs['rig-sim'], edds_dep, io_dep],
    install : true) }
elif fs.exists('main.c')
  service_exes += { 'rig-sim' : executable('epsil-rig-sim', 'main.c',
    include_directories : top_inc, dependencies : [edds_dep, io_dep] + svc_common_deps, install : true) }
endif
