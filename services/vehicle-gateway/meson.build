_step = 'vehicle-gateway.c'
_extra = []
if fs.exists('vehicle-gateway_extra.c')
  _extra += 'vehicle-gateway_extra.c'
endif
if fs.exists(_step)
  _lib = static_library('step_' + 'vehicle-gateway'.underscorify(), [_step] + _extra,
    include_directories : top_inc, dependencies : svc_common_deps + [io_dep])
  step_libs += { 'vehicle-gateway' : declare_dependency(link_with : _lib, dependencies : svc_common_deps + [io_dep]) }
endif
if fs.exists('main.c') and 'vehicle-gateway' in step_libs
  service_exes += { 'vehicle-gateway' : executable('epsil-vehicle-gateway', 'main.c',
    include_directories : top_inc, dependencies : [step_libs['vehicle-gateway'], edds_dep, io_dep],
    install : true) }
elif fs.exists('main.c')
  service_exes += { 'vehicle-gateway' : executable('epsil-vehicle-gateway', 'main.c',
    include_directories : top_inc, dependencies : [edds_dep, io_dep] + svc_common_deps, install : true) }
endif
