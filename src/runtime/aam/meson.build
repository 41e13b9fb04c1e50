version_h = configure_file(
  input : 'version.h.in',
  output : 'version.h',
  configuration : {
    'version' : meson.project_version(),
    'cascade_dir' : get_option('cascade_dir'),
    'detector_install_dir' : detector_install_dir,
    'have_dlib' : dlib_dep.found() ? 1 : 0,
  })
