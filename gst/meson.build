# The aamfaceswap GStreamer plugin: one element, a thin adapter from GStreamer
# properties, caps and buffers to aam::FaceSwapper.

plugin_conf = configuration_data()
plugin_conf.set_quoted('PACKAGE', meson.project_name())
plugin_conf.set_quoted('VERSION', meson.project_version())
plugin_conf.set_quoted('GST_LICENSE', 'LGPL')
# What gst-inspect-1.0 shows as the plugin's package, origin and release
# date, as in gst-plugins-*: a distribution sets package-name and
# package-origin to its own.
package_origin = get_option('package-origin')
if not (package_origin.startswith('https://') or package_origin.startswith('http://'))
  error('package-origin must be a URL (http:// or https://), not \'@0@\''.format(package_origin))
endif
plugin_conf.set_quoted('GST_PACKAGE_NAME', get_option('package-name'))
plugin_conf.set_quoted('GST_PACKAGE_ORIGIN', package_origin)
plugin_conf.set_quoted('GST_PACKAGE_RELEASE_DATETIME', release_date)

plugins_install_dir = get_option('libdir') / 'gstreamer-1.0'

# Where the shipped models are installed: the defaults of source-model and
# target-model (AAMFACESWAP_MODEL_DIR overrides it for uninstalled builds).
plugin_conf.set_quoted('AAMFACESWAP_MODELS_DIR', models_full_dir)
# The same folder relative to the installed plugin's, so that a prefix moved
# elsewhere (an unpacked --destdir tree, a bundle) still finds its models.
# Empty when libdir or datadir is outside the prefix: then only the
# absolute path is tried.
models_from_plugin_dir = ''
if not plugins_install_dir.startswith('/') and not models_install_dir.startswith('/')
  foreach part : plugins_install_dir.split('/')
    if part != '' and part != '.'
      models_from_plugin_dir += '../'
    endif
  endforeach
  models_from_plugin_dir += models_install_dir
endif
plugin_conf.set_quoted('AAMFACESWAP_MODELS_FROM_PLUGIN_DIR', models_from_plugin_dir)
plugin_config_h = configure_file(output : 'config.h', configuration : plugin_conf)

# Keep the statically linked core's symbols private to the plugin, so that
# an application linking its own copy of the core cannot clash with it.
plugin_link_args = cpp.get_supported_link_arguments('-Wl,--exclude-libs,ALL')

aamfaceswap_plugin = shared_module('gstaamfaceswap',
  'gstaamfaceswap.cpp', plugin_config_h,
  cpp_args : ['-DHAVE_CONFIG_H'],
  dependencies : [gst_dep, gst_base_dep, gst_video_dep, glib_dep, aamruntime_dep],
  link_args : plugin_link_args,
  gnu_symbol_visibility : 'hidden',
  install : true,
  install_dir : plugins_install_dir)

# For the tests: GST_PLUGIN_PATH of the uninstalled plugin.
aamfaceswap_plugin_dir = meson.current_build_dir()
