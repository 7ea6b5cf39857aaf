# Analysis of runs: force tracking (eq. 19), the diagnose engine, identification, metrics, the
# run generator. Pure computation on run tables; the commands in tools/ call it.
analysis_srcs = ['analyze.c']
# diagnose: one engine, the steering and actuator levels as tables
analysis_srcs += ['diagnose.c', 'diagnose_fit.c', 'diagnose_steering.c', 'diagnose_steering_fit.c', 'diagnose_steering_effects.c', 'diagnose_steering_ring.c',
  'diagnose_actuator.c', 'diagnose_actuator_fit.c', 'diagnose_report.c', 'diagnose_ci.c',
  'diagnose_unexplained.c', 'generator.c', 'generator_design.c', 'generator_actuator.c', 'generator_ooc.c']
# identification estimators and procedures, on-centre metrics
analysis_srcs += ['ident.c', 'ident_analyze.c', 'ident_rig.c', 'ident_procedures.c', 'ident_report.c', 'metrics.c', 'metrics_report.c']
analysis_srcs += ['frf.c']
# validation against repeated runs (epsil validate)
analysis_srcs += ['validate.c', 'validate_sim.c', 'validate_report.c']
analysis_lib = static_library('epsil_analysis', analysis_srcs, include_directories : top_inc,
  dependencies : [sim_dep, io_dep, signal_dep, cjson_dep])
analysis_dep = declare_dependency(link_with : analysis_lib,
  dependencies : [sim_dep, io_dep, signal_dep, cjson_dep])
