# Each service: NAME.c (pure step, linked by tools and tests) + main.c (thin DDS shell).
step_libs = {}
service_exes = {}
svc_common_deps = [control_dep, model_dep, core_dep, idl_dep, m_dep]
foreach svc : ['rig-sim', 'rack-fusion', 'vehicle-gateway', 'shaper', 'actuator-controller', 'recorder']
  subdir(svc)
endforeach

# epsil-compose: the control services' mains built in, several services in one process
# (services/compose/main.c).
compose_libs = []
foreach svc : ['rig-sim', 'rack-fusion', 'vehicle-gateway', 'shaper', 'actuator-controller']
  compose_libs += static_library('compose_' + svc.underscorify(), svc / 'main.c',
    c_args : '-DEPSIL_SVC_MAIN=epsil_' + svc.underscorify() + '_main',
    include_directories : top_inc, dependencies : [step_libs[svc], edds_dep, io_dep])
endforeach
subdir('compose')
