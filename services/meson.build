# Each service: NAME.c (pure step, linked by tools and tests) + main.c (thin DDS shell).
step_libs = {}
service_exes = {}
svc_common_deps = [control_dep, model_dep, core_dep, idl_dep, sundials_dep, m_dep]
foreach svc : ['rig-sim', 'rack-fusion', 'vehicle-gateway', 'shaper', 'actuator-controller', 'recorder']
  subdir(svc)
endforeach
