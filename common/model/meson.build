# Pure physics.
model_lib = static_library('epsil_model',
  'steering.c', 'eps.c', 'tyre.c', 'vehicle_model.c', 'kingpin.c', 'track.c', 'manoeuvre.c', 'manoeuvre_cal.c', 'driver.c',
  'rig.c', 'actuator.c', 'bench.c',
  include_directories : top_inc, dependencies : [core_dep])
model_dep = declare_dependency(link_with : model_lib, dependencies : [core_dep])
