# Run files (CSV, HDF5), statistics, plots. Add new sources to this list.
io_candidates = ['runfile.c', 'runfile_csv.c', 'runfile_hdf5.c', 'stats.c', 'plot.c',
  'analyze.c', 'progress.c']
io_srcs = []
foreach f : io_candidates
  if fs.exists(f)
    io_srcs += f
  endif
endforeach
io_lib = static_library('epsil_io', io_srcs,
  include_directories : top_inc, dependencies : [core_dep, hdf5_dep, cairo_dep, cjson_dep, m_dep])
io_dep = declare_dependency(link_with : io_lib,
  dependencies : [core_dep, hdf5_dep, cairo_dep, cjson_dep, m_dep])
