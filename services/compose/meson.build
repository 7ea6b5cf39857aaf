service_exes += { 'compose' : executable('epsil-compose', 'main.c',
  include_directories : top_inc, link_with : compose_libs,
  dependencies : [edds_dep, io_dep] + svc_common_deps + [step_libs['rig-sim'], step_libs['rack-fusion'],
    step_libs['vehicle-gateway'], step_libs['shaper'], step_libs['actuator-controller']],
  install : true) }
