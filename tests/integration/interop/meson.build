# Outside DDS clients (docs/interop.md): a Fast DDS 2.9 subscriber, its C++ types generated at
# build time by fastddsgen from idl/, and a Cyclone C one join a running `epsil up --profile
# net` (plain and ROS 2 names) and must receive RackState and both sides' ActuatorFeedback equal
# to the recording.
# Its own folder: fastddsgen's epsil_rig.h / epsil_control.h (C++) land in this build
# directory, where they must not shadow idlc's C headers of the same names for the other tests.
interop_check = executable('interop_check', 'interop_check.c',
  include_directories : top_inc, dependencies : [io_dep],
  implicit_include_directories : false) # idlc's epsil_*.h, not fastddsgen's beside it
# a Cyclone C client on its own: the idlc types, its own participant, none of common/dds
cyclone_sub = executable('epsil-cyclone-sub', 'cyclone_sub.c',
  dependencies : [idl_dep, ddsc_dep],
  implicit_include_directories : false)
_fastddsgen = find_program('fastddsgen', required : false)
_fastdds_sub_path = ''
_fastdds_deps = []
if _fastddsgen.found() and add_languages('cpp', required : false, native : false)
  _cxx = meson.get_compiler('cpp')
  _fastrtps = _cxx.find_library('fastrtps', required : false)
  _fastcdr = _cxx.find_library('fastcdr', required : false)
  if _fastrtps.found() and _fastcdr.found() and _cxx.has_header('fastdds/dds/domain/DomainParticipant.hpp')
    _fastdds_types = custom_target('fastdds_types',
      input : files('../../../idl/epsil_control.idl', '../../../idl/epsil_rig.idl'),
      output : ['epsil_control.cxx', 'epsil_control.h', 'epsil_controlPubSubTypes.cxx', 'epsil_controlPubSubTypes.h',
                'epsil_rig.cxx', 'epsil_rig.h', 'epsil_rigPubSubTypes.cxx', 'epsil_rigPubSubTypes.h'],
      command : [_fastddsgen, '-replace', '-d', '@OUTDIR@', '@INPUT@'])
    _fastdds_sub = executable('epsil-fastdds-sub', 'fastdds_sub.cpp', _fastdds_types,
      dependencies : [_fastrtps, _fastcdr, dependency('threads')],
      override_options : ['werror=false']) # fastddsgen's generated code is not ours to fix
    _fastdds_sub_path = _fastdds_sub.full_path()
    _fastdds_deps = [_fastdds_sub]
  endif
endif
foreach m : [['fastdds', '180', []], ['fastdds-ros2', '181', ['--ros2']]]
  test('interop-' + m[0], find_program('bash'),
    args : [files('test_fastdds.sh'), epsil_exe.full_path(), _fastdds_sub_path, files('fastdds-epsil.xml'),
            cyclone_sub.full_path(), meson.project_source_root() / 'deploy' / 'cyclonedds-net.xml',
            interop_check.full_path(), m[1]] + m[2],
    depends : [epsil_exe, interop_check, cyclone_sub] + _fastdds_deps + _svc_deps,
    suite : 'integration', timeout : 60, is_parallel : false)
endforeach
