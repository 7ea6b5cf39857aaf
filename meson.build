project('epsil', 'c',
  version : '0.1.0',
  license : 'MIT',
  meson_version : '>= 1.0.0',
  default_options : ['c_std=c11', 'warning_level=2', 'werror=true', 'buildtype=debugoptimized'])

cc = meson.get_compiler('c')
add_project_arguments('-D_GNU_SOURCE', '-Wno-format-truncation', language : 'c')

m_dep       = cc.find_library('m')
thread_dep  = dependency('threads')
inih_dep    = dependency('inih')
cjson_dep   = dependency('libcjson')
hdf5_dep    = dependency('hdf5-serial')
cairo_dep   = dependency('cairo')
cmocka_dep  = dependency('cmocka', required : get_option('tests'))
systemd_dep = dependency('libsystemd', required : false)
ddsc_dep    = dependency('CycloneDDS', method : 'pkg-config')
sundials_dep = dependency('SUNDIALS', method : 'cmake',
  modules : ['SUNDIALS::cvode', 'SUNDIALS::nvecserial', 'SUNDIALS::sunlinsoldense', 'SUNDIALS::sunmatrixdense'])
idlc = find_program('idlc')

git_rev = run_command('git', '-C', meson.project_source_root(), 'describe', '--always', '--dirty',
  check : false).stdout().strip()
if git_rev == ''
  git_rev = 'unknown'
endif
add_project_arguments('-DEPSIL_BUILD_REV="' + git_rev + '"', language : 'c')
add_project_arguments('-DEPSIL_SOURCE_ROOT="' + meson.project_source_root() + '"', language : 'c')

top_inc = include_directories('.', 'common', 'services')

subdir('idl')
subdir('common')
subdir('services')
subdir('common/sim')
subdir('common/analysis')
subdir('common/supervise')
subdir('common/dashboard')
subdir('tools')
subdir('deploy')
subdir('share')
if get_option('tests')
  subdir('tests')
endif
