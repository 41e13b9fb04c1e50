# The aamfaceswap GStreamer plugin: one element, a thin adapter from GStreamer
# properties, caps and buffers to aam::FaceSwapper.

plugin_conf = configuration_data()
plugin_conf.set_quoted('PACKAGE', meson.project_name())
plugin_conf.set_quoted('VERSION', meson.project_version())
plugin_conf.set_quoted('GST_LICENSE', 'LGPL')
plugin_conf.set_quoted('GST_PACKAGE_NAME', 'aamfaceswap')
plugin_conf.set_quoted('GST_PACKAGE_ORIGIN', 'aamfaceswap source tree')
# Where the shipped models are installed: the defaults of source-model and
# target-model (AAMFACESWAP_MODEL_DIR overrides it for uninstalled builds).
plugin_conf.set_quoted('AAMFACESWAP_MODELS_DIR', models_full_dir)
plugin_config_h = configure_file(output : 'config.h', configuration : plugin_conf)

plugins_install_dir = get_option('libdir') / 'gstreamer-1.0'

# Keep the statically linked core's symbols private to the plugin, so that
# an application linking its own copy of the core cannot clash with it.
plugin_link_args = cpp.get_supported_link_arguments('-Wl,--exclude-libs,ALL')

aamfaceswap_plugin = shared_module('gstaamfaceswap',
  'gstaamfaceswap.cpp', plugin_config_h,
  cpp_args : ['-DHAVE_CONFIG_H'],
  dependencies : [gst_dep, gst_base_dep, gst_video_dep, glib_dep, aamcore_dep],
  link_args : plugin_link_args,
  gnu_symbol_visibility : 'hidden',
  install : true,
  install_dir : plugins_install_dir)

# For the tests: GST_PLUGIN_PATH of the uninstalled plugin.
aamfaceswap_plugin_dir = meson.current_build_dir()
