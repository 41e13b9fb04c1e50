# The shipped models, installed where the element looks for its defaults.
shipped_models = files('generic-ibug68.aam', 'franck-ibug68.aam', 'cap12-ibug68.aam')
install_data(shipped_models, install_dir : models_install_dir)
models_source_dir = meson.current_source_dir()
