# The live dashboard: the pure part (display bins, eq. 19 pairing, verdict, JSON frames) and the
# live part (its own DDS readers, the civetweb server of share/dashboard/), for epsil dashboard
# and epsil up --dashboard.
dash_frame_lib = static_library('epsil_dash_frame', 'frame.c',
  include_directories : top_inc, dependencies : [idl_dep, cjson_dep, m_dep])
dash_frame_dep = declare_dependency(link_with : dash_frame_lib, dependencies : [idl_dep, cjson_dep, m_dep])
civetweb_dep = cc.find_library('civetweb', has_headers : ['civetweb.h'])
dashboard_lib = static_library('epsil_dashboard', 'dashboard.c', 'dashboard_http.c',
  include_directories : top_inc,
  c_args : ['-DEPSIL_DASHBOARD_INSTALL_DIR="' + (get_option('prefix') / get_option('datadir') / 'epsil' / 'dashboard') + '"'],
  dependencies : [dash_frame_dep, analysis_dep, io_dep, edds_dep, core_dep, civetweb_dep, thread_dep])
dashboard_dep = declare_dependency(link_with : dashboard_lib,
  dependencies : [dash_frame_dep, analysis_dep, io_dep, edds_dep, core_dep, civetweb_dep, thread_dep])
