# shaper: the pure step (shaper.c, linked by tools and tests) and its DDS main.
_lib = static_library('step_shaper', 'shaper.c',
  include_directories : top_inc, dependencies : svc_common_deps + [io_dep])
step_libs += { 'shaper' : declare_dependency(link_with : _lib, dependencies : svc_common_deps + [io_dep]) }
# (the lockstep pre-roll's rule is the vehicle-gateway's: vehicle-gateway.h, epsil_preroll)
service_exes += { 'shaper' : executable('epsil-shaper', 'main.c',
  include_directories : top_inc, dependencies : [step_libs['shaper'], step_libs['vehicle-gateway'], edds_dep, io_dep],
  install : true) }
