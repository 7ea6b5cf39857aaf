core_args = []
if systemd_dep.found()
  core_args += '-DEPSIL_HAVE_SYSTEMD'
endif
core_lib = static_library('epsil_core',
  'error.c', 'log.c', 'clock.c', 'histogram.c', 'notify.c', 'params.c',
  include_directories : top_inc, c_args : core_args,
  dependencies : [inih_dep, m_dep, systemd_dep])
core_dep = declare_dependency(link_with : core_lib, include_directories : top_inc,
  dependencies : [inih_dep, m_dep, systemd_dep])
