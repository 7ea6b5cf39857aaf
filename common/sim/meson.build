# The whole bench chain in one process: the services' step functions in the cycle's order.
sim_step_deps = []
foreach svc, d : step_libs
  sim_step_deps += d
endforeach
sim_lib = static_library('epsil_sim', 'lockstep.c', 'replay.c', include_directories : top_inc,
  dependencies : sim_step_deps + [io_dep, control_dep, model_dep, core_dep, sundials_dep])
sim_dep = declare_dependency(link_with : sim_lib,
  dependencies : sim_step_deps + [io_dep, control_dep, model_dep, core_dep, sundials_dep])
