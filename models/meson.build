# The shipped models, installed where the element looks for its defaults.
shipped_models = files('generic-ibug68.aam', 'franck-ibug68.aam', 'cap12-ibug68.aam')
install_data(shipped_models, install_dir : models_install_dir)
models_source_dir = meson.current_source_dir()

# Rebuilding the generic model labels the IMM faces with dlib's shape
# predictor (Debian libdlib-dev, libdlib-data); optional, only for
# models/build-models.sh (dlib_dep is looked for in the top meson.build).
if dlib_dep.found()
  dlib_label = executable('dlib-label', 'tools/dlib-label.cpp', dependencies : [aamtraining_dep, dlib_dep])
endif
