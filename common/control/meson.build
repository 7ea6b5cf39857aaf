# Pure control laws. Add new sources to this list.
control_candidates = ['pid.c', 'feedforward.c', 'fsm.c', 'rocker_correction.c', 'filters.c',
  'shaper_model.c', 'kalman.c']
control_srcs = []
foreach f : control_candidates
  if fs.exists(f)
    control_srcs += f
  endif
endforeach
control_lib = static_library('epsil_control', control_srcs,
  include_directories : top_inc, dependencies : [model_dep])
control_dep = declare_dependency(link_with : control_lib, dependencies : [model_dep])
