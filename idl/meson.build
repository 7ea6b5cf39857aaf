# idlc generates C types and topic descriptors at build time.
idl_names = ['epsil_rig', 'epsil_control', 'epsil_vehicle', 'epsil_health']
idl_srcs = []
idl_hdrs = []
foreach n : idl_names
  t = custom_target('idl_' + n,
    input : n + '.idl',
    output : [n + '.c', n + '.h'],
    command : [idlc, '-o', '@OUTDIR@', '@INPUT@'])
  idl_srcs += t
  idl_hdrs += t[1]
endforeach
idl_lib = static_library('epsil_idl', idl_srcs,
  dependencies : ddsc_dep,
  c_args : ['-Wno-unused-parameter', '-Wno-missing-field-initializers'])
# headers as sources: consumers wait for idlc, the C files are compiled once, here
idl_dep = declare_dependency(link_with : idl_lib, sources : idl_hdrs,
  include_directories : include_directories('.'), dependencies : ddsc_dep)
