# idlc generates C types and topic descriptors at build time.
idl_names = ['epsil_rig', 'epsil_control', 'epsil_vehicle', 'epsil_health']
idl_srcs = []
idl_hdrs = []
idl_files = []
foreach n : idl_names
  t = custom_target('idl_' + n,
    input : n + '.idl',
    output : [n + '.c', n + '.h'],
    command : [idlc, '-o', '@OUTDIR@', '@INPUT@'])
  idl_srcs += t
  idl_hdrs += t[1]
  idl_files += files(n + '.idl')
endforeach
# The field tables of every IDL struct (name, kind, C type, offset, count, unit, key), for the
# recorder, the recording format and the sample checks: epsil_fields.h, from the same files.
python3 = find_program('python3')
fields_name = 'epsil_fields'
idl_fields = custom_target('idl_fields',
  input : idl_files,
  output : [fields_name + '.h', fields_name + '.c'],
  depend_files : files('gen_fields.py'),
  command : [python3, files('gen_fields.py'), '@OUTPUT0@', '@OUTPUT1@', '@INPUT@'])
idl_srcs += idl_fields
idl_hdrs += idl_fields[0]
idl_lib = static_library('epsil_idl', idl_srcs,
  dependencies : ddsc_dep,
  c_args : ['-Wno-unused-parameter', '-Wno-missing-field-initializers'])
# headers as sources: consumers wait for idlc, the C files are compiled once, here
idl_dep = declare_dependency(link_with : idl_lib, sources : idl_hdrs,
  include_directories : include_directories('.'), dependencies : ddsc_dep)
