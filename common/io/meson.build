# Run files (CSV, HDF5), plots, progress, and the recording format (the recorder's HDF5 file:
# recording_h5.c writes and reads it, recording.c loads and joins it; the topics' members from
# the generated field tables, idl_dep).
io_lib = static_library('epsil_io',
  'runfile.c', 'runfile_csv.c', 'runfile_hdf5.c', 'runfile_gaps.c', 'runfile_plain.c', 'plot.c', 'progress.c', 'recording_h5.c', 'recording_meta.c', 'recording.c', 'mcap.c', 'recording_mcap.c',
  include_directories : top_inc, dependencies : [core_dep, signal_dep, idl_dep, hdf5_dep, cairo_dep, cjson_dep, m_dep])
io_dep = declare_dependency(link_with : io_lib,
  dependencies : [core_dep, signal_dep, idl_dep, hdf5_dep, cairo_dep, cjson_dep, m_dep])
