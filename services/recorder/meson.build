# recorder: the pure step (recorder.c, linked by tools and tests) and its DDS main.
_lib = static_library('step_recorder', 'recorder.c', 'recorder_extra.c',
  include_directories : top_inc, dependencies : svc_common_deps + [io_dep])
step_libs += { 'recorder' : declare_dependency(link_with : _lib, dependencies : svc_common_deps + [io_dep]) }
service_exes += { 'recorder' : executable('epsil-recorder', 'main.c',
  include_directories : top_inc, dependencies : [step_libs['recorder'], edds_dep, io_dep],
  install : true) }
