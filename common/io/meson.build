# Run files (CSV, HDF5), plots, progress.
io_lib = static_library('epsil_io',
  'runfile.c', 'runfile_csv.c', 'runfile_hdf5.c', 'plot.c', 'progress.c',
  include_directories : top_inc, dependencies : [core_dep, signal_dep, hdf5_dep, cairo_dep, cjson_dep, m_dep])
io_dep = declare_dependency(link_with : io_lib,
  dependencies : [core_dep, signal_dep, hdf5_dep, cairo_dep, cjson_dep, m_dep])
