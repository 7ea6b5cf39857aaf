# recorder: the pure step (recorder.c, linked by tools and tests) and its DDS main; the file
# format is common/io (io/recording_h5.h).
_lib = static_library('step_recorder', 'recorder.c',
  include_directories : top_inc, dependencies : svc_common_deps + [io_dep])
step_libs += { 'recorder' : declare_dependency(link_with : _lib, dependencies : svc_common_deps + [io_dep]) }
service_exes += { 'recorder' : executable('epsil-recorder', 'main.c',
  include_directories : top_inc, dependencies : [step_libs['recorder'], edds_dep, io_dep],
  install : true) }
# the same main as a function (epsil_recorder_main), for `epsil bench recorder --publish`, which
# hosts it in its own process as epsil-compose hosts the control services
recorder_host_lib = static_library('host_recorder', 'main.c',
  c_args : '-DEPSIL_SVC_MAIN=epsil_recorder_main',
  include_directories : top_inc, dependencies : [step_libs['recorder'], edds_dep, io_dep])
