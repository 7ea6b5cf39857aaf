# The dashboard's page (epsil dashboard, epsil up --dashboard): data, installed, not built.
install_data('dashboard/index.html', 'dashboard/app.js', 'dashboard/style.css',
  install_dir : get_option('datadir') / 'epsil' / 'dashboard')
