# Pure control laws.
control_lib = static_library('epsil_control',
  'pid.c', 'feedforward.c', 'fsm.c', 'rocker_correction.c', 'filters.c', 'shaper_model.c',
  'kalman.c',
  include_directories : top_inc, dependencies : [model_dep])
control_dep = declare_dependency(link_with : control_lib, dependencies : [model_dep])
