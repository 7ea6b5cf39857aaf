_step = 'recorder.c'
_extra = []
if fs.exists('recorder_extra.c')
  _extra += 'recorder_extra.c'
endif
if fs.exists(_step)
  _lib = static_library('step_' + 'recorder'.underscorify(), [_step] + _extra,
    include_directories : top_inc, dependencies : svc_common_deps + [io_dep])
  step_libs += { 'recorder' : declare_dependency(link_with : _lib, dependencies : svc_common_deps + [io_dep]) }
endif
if fs.exists('main.c') and 'recorder' in step_libs
  service_exes += { 'recorder' : executable('epsil-recorder', 'main.c',
    include_directories : top_inc, dependencies : [step_libs['recorder'], edds_dep, io_dep],
    install : true) }
elif fs.exists('main.c')
  service_exes += { 'recorder' : executable('epsil-recorder', 'main.c',
    include_directories : top_inc, dependencies : [edds_dep, io_dep] + svc_common_deps, install : true) }
endif
