subdir('unit')
subdir('integration')
subdir('replay')
