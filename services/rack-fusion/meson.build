_step = 'rack-fusion.c'
_extra = []
if fs.exists('rack-fusion_extra.c')
  _extra += 'rack-fusion_extra.c'
endif
if fs.exists(_step)
  _lib = static_library('step_' + 'rack-fusion'.underscorify(), [_step] + _extra,
    include_directories : top_inc, dependencies : svc_common_deps + [io_dep])
  step_libs += { 'rack-fusion' : declare_dependency(link_with : _lib, dependencies : svc_common_deps + [io_dep]) }
endif
if fs.exists('main.c') and 'rack-fusion' in step_libs
  service_exes += { 'rack-fusion' : executable('epsil-rack-fusion', 'main.c',
    include_directories : top_inc, dependencies : [step_libs['rack-fusion'], edds_dep, io_dep],
    install : true) }
elif fs.exists('main.c')
  service_exes += { 'rack-fusion' : executable('epsil-rack-fusion', 'main.c',
    include_directories : top_inc, dependencies : [edds_dep, io_dep] + svc_common_deps, install : true) }
endif
