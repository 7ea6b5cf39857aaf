# rack-fusion: the pure step (rack-fusion.c, linked by tools and tests) and its DDS main.
_lib = static_library('step_rack_fusion', 'rack-fusion.c',
  include_directories : top_inc, dependencies : svc_common_deps + [io_dep])
step_libs += { 'rack-fusion' : declare_dependency(link_with : _lib, dependencies : svc_common_deps + [io_dep]) }
service_exes += { 'rack-fusion' : executable('epsil-rack-fusion', 'main.c',
  include_directories : top_inc, dependencies : [step_libs['rack-fusion'], edds_dep, io_dep],
  install : true) }
