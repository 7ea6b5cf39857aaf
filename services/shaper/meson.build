_step = 'shaper.c'
_extra = []
if fs.exists('shaper_extra.c')
  _extra += 'shaper_extra.c'
endif
if fs.exists(_step)
  _lib = static_library('step_' + 'shaper'.underscorify(), [_step] + _extra,
    include_directories : top_inc, dependencies : svc_common_deps + [io_dep])
  step_libs += { 'shaper' : declare_dependency(link_with : _lib, dependencies : svc_common_deps + [io_dep]) }
endif
if fs.exists('main.c') and 'shaper' in step_libs
  service_exes += { 'shaper' : executable('epsil-shaper', 'main.c',
    include_directories : top_inc, dependencies : [step_libs['shaper'], edds_dep, io_dep],
    install : true) }
elif fs.exists('main.c')
  service_exes += { 'shaper' : executable('epsil-shaper', 'main.c',
    include_directories : top_inc, dependencies : [edds_dep, io_dep] + svc_common_deps, install : true) }
endif
