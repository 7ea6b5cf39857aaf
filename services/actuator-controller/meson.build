_step = 'actuator-controller.c'
_extra = []
if fs.exists('actuator-controller_extra.c')
  _extra += 'actuator-controller_extra.c'
endif
if fs.exists(_step)
  _lib = static_library('step_' + 'actuator-controller'.underscorify(), [_step] + _extra,
    include_directories : top_inc, dependencies : svc_common_deps + [io_dep])
  step_libs += { 'actuator-controller' : declare_dependency(link_with : _lib, dependencies : svc_common_deps + [io_dep]) }
endif
if fs.exists('main.c') and 'actuator-controller' in step_libs
  service_exes += { 'actuator-controller' : executable('epsil-actuator-controller', 'main.c',
    include_directories : top_inc, dependencies : [step_libs['actuator-controller'], edds_dep, io_dep],
    install : true) }
elif fs.exists('main.c')
  service_exes += { 'actuator-controller' : executable('epsil-actuator-controller', 'main.c',
    include_directories : top_inc, dependencies : [edds_dep, io_dep] + svc_common_deps, install : true) }
endif
