# Pure physics. Add new sources to this list.
model_candidates = ['steering.c', 'tyre.c', 'vehicle_model.c', 'kingpin.c', 'track.c', 'manoeuvre.c',
  'driver.c', 'rig.c', 'actuator.c', 'bench.c']
model_srcs = []
foreach f : model_candidates
  if fs.exists(f)
    model_srcs += f
  endif
endforeach
model_lib = static_library('epsil_model', model_srcs,
  include_directories : top_inc, dependencies : [core_dep])
model_dep = declare_dependency(link_with : model_lib, dependencies : [core_dep])
