# vehicle-gateway: the pure step (vehicle-gateway.c, linked by tools and tests) and its DDS main.
_lib = static_library('step_vehicle_gateway', 'vehicle-gateway.c',
  include_directories : top_inc, dependencies : svc_common_deps + [io_dep])
step_libs += { 'vehicle-gateway' : declare_dependency(link_with : _lib, dependencies : svc_common_deps + [io_dep]) }
service_exes += { 'vehicle-gateway' : executable('epsil-vehicle-gateway', 'main.c',
  include_directories : top_inc, dependencies : [step_libs['vehicle-gateway'], edds_dep, io_dep],
  install : true) }
