# Cyclone XML profiles are data: installed, not built.
install_data('cyclonedds-shm.xml', 'cyclonedds-net.xml', 'cyclonedds-net-secure.xml',
  install_dir : get_option('datadir') / 'epsil')
