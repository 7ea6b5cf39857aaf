# Statistics and signal processing on sampled data: moments, percentiles, histograms and KDE,
# fits, zero-phase low-pass, derivatives, FFT, Welch PSD, cross-correlation.
signal_lib = static_library('epsil_signal', 'stats.c', include_directories : top_inc,
  dependencies : [m_dep])
signal_dep = declare_dependency(link_with : signal_lib, dependencies : [m_dep])
