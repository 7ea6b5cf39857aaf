# Analysis of runs: force tracking (eq. 19), the diagnose engine, identification, metrics, the
# run generator. Pure computation on run tables; the commands in tools/ call it.
analysis_srcs = ['analyze.c']
# diagnose: one engine, the steering and actuator levels as tables
analysis_srcs += []
# identification estimators and procedures, on-centre metrics
analysis_srcs += []
analysis_srcs += ['frf.c']
analysis_lib = static_library('epsil_analysis', analysis_srcs, include_directories : top_inc,
  dependencies : [sim_dep, io_dep, signal_dep, cjson_dep])
analysis_dep = declare_dependency(link_with : analysis_lib,
  dependencies : [sim_dep, io_dep, signal_dep, cjson_dep])
