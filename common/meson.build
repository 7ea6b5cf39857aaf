# The libraries below the services, lowest first. common/sim and common/analysis link the
# services' steps and are visited after services/ (top-level meson.build).
subdir('core')
subdir('signal')
subdir('model')
subdir('control')
subdir('io')
subdir('dds')
