# Cyclone XML profiles and systemd units are data: installed, not built.
install_data(run_command('sh', '-c', 'ls *.xml 2>/dev/null || true', check : false).stdout().split(),
  install_dir : get_option('datadir') / 'epsil')
