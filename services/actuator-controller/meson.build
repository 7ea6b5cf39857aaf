# actuator-controller: the pure step (actuator-controller.c, linked by tools and tests) and its DDS main.
_lib = static_library('step_actuator_controller', 'actuator-controller.c',
  include_directories : top_inc, dependencies : svc_common_deps + [io_dep])
step_libs += { 'actuator-controller' : declare_dependency(link_with : _lib, dependencies : svc_common_deps + [io_dep]) }
service_exes += { 'actuator-controller' : executable('epsil-actuator-controller', 'main.c',
  include_directories : top_inc, dependencies : [step_libs['actuator-controller'], edds_dep, io_dep],
  install : true) }
