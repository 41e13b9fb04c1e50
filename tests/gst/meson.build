# Element, pipeline and embedding tests of the aamfaceswap GStreamer element (issue 5).
# Suite 'gst': no shared data needed except by gst_pipeline_data, which skips
# (exit 77) without it. Every test has its own GST_REGISTRY, so that tests
# running in parallel never share a registry file.
gst_check_dep = dependency('gstreamer-check-1.0', version : gst_req, required : get_option('tests'))
if not gst_check_dep.found()
  subdir_done()
endif

gst_test_vars = {
  'AAM_SHARED_DATA' : shared_data_dir,
  'AAMFACESWAP_MODEL_DIR' : models_source_dir,
  'GST_PLUGIN_PATH' : aamfaceswap_plugin_dir,
  'GST_PLUGIN_PATH_1_0' : aamfaceswap_plugin_dir,
}

gst_test_deps = [gst_dep, gst_base_dep, gst_video_dep, gst_controller_dep, gst_check_dep, glib_dep,
  test_support_dep, gtest_nomain_dep]
gst_test_support = static_library('gst_test_support', 'gst_test_support.cpp',
  dependencies : gst_test_deps)
gst_test_support_dep = declare_dependency(link_with : gst_test_support, dependencies : gst_test_deps)

# GoogleTest programs driving the element through GstHarness.
foreach name : ['formats', 'properties', 'stream', 'start', 'faces', 'reliability', 'stress', 'citizen']
  exe = executable('test_element_' + name, 'test_element_' + name + '.cpp', 'gst_test_main.cpp',
    dependencies : gst_test_support_dep)
  env = environment(gst_test_vars)
  env.set('GST_REGISTRY', meson.current_build_dir() / 'registry-element_' + name + '.bin')
  test('element_' + name, exe, env : env, suite : 'gst', depends : aamfaceswap_plugin, timeout : 300)
endforeach

# The whole pipeline over the shared webcam video, decoded and compared with
# the same pipeline with identity in the element's place.
gst_app_dep = dependency('gstreamer-app-1.0', version : gst_req)
pipeline_data = executable('test_pipeline_data', 'test_pipeline_data.cpp',
  dependencies : [gst_test_support_dep, gst_app_dep])
pipeline_env = environment(gst_test_vars)
pipeline_env.set('GST_REGISTRY', meson.current_build_dir() / 'registry-pipeline_data.bin')
test('gst_pipeline_data', pipeline_data, env : pipeline_env, suite : ['gst', 'data'],
  depends : aamfaceswap_plugin, timeout : 900)

# A picture of a face for the command-line and embedding tests.

launch_env = environment(gst_test_vars)
launch_env.set('GST_REGISTRY', meson.current_build_dir() / 'registry-launch.bin')
test('launch', bash, args : [files('test_launch.sh'), render_face], env : launch_env, suite : 'gst',
  depends : [aamfaceswap_plugin, render_face], timeout : 300)

# The embedding examples of docs/embedding.md, run on a rendered face.
add_languages('c', native : false, required : true)
embed_c = executable('embed', '../../examples/embed.c', dependencies : gst_dep)
embed_c_env = environment(gst_test_vars)
embed_c_env.set('GST_REGISTRY', meson.current_build_dir() / 'registry-embed_c.bin')
test('embed_c', bash, args : [files('test_embed.sh'), render_face, embed_c], env : embed_c_env, suite : 'gst',
  depends : [aamfaceswap_plugin, render_face, embed_c], timeout : 120)

# Debian's python3-gst-1.0 is importable by /usr/bin/python3 only.
system_python = find_program('/usr/bin/python3', required : false)
if system_python.found()
  embed_py_env = environment(gst_test_vars)
  embed_py_env.set('GST_REGISTRY', meson.current_build_dir() / 'registry-embed_py.bin')
  test('embed_py', bash,
    args : [files('test_embed.sh'), render_face, system_python.full_path(), files('../../examples/embed.py')],
    env : embed_py_env, suite : 'gst', depends : [aamfaceswap_plugin, render_face], timeout : 120)

  # docs/embedding.md quotes the examples as they are; docs/usage.md has a
  # row for every property.
  docs_env = environment(gst_test_vars)
  docs_env.set('GST_REGISTRY', meson.current_build_dir() / 'registry-docs.bin')
  test('docs', bash, args : [files('test_docs.sh'), meson.project_source_root(), system_python.full_path()],
    env : docs_env, suite : 'gst', depends : aamfaceswap_plugin, timeout : 60)
endif

# Frames per second and the element's per-frame cost over the shared data
# (prints figures, never fails on timing; skips without the data).
bench_element = executable('bench_element', 'bench_element.cpp', dependencies : gst_test_support_dep)
bench_env = environment(gst_test_vars)
bench_env.set('GST_REGISTRY', meson.current_build_dir() / 'registry-bench_element.bin')
benchmark('bench_element', bench_element, env : bench_env, depends : aamfaceswap_plugin, timeout : 1200)
# (In the suite beside other tests: rough times; the benchmark runs alone.)
test('bench_element', bench_element, env : bench_env, suite : 'bench', depends : aamfaceswap_plugin,
  timeout : 1200)

# Resident memory over 100,000 frames without a face and 20,000 with a
# tracked one (prints figures, never fails on them; docs/reliability.md):
# `meson test --benchmark bench_soak`. The suite's run is a fifth as long
# (the whole run took 16 minutes of a loaded CI machine).
bench_soak = executable('bench_soak', 'bench_soak.cpp', dependencies : gst_test_support_dep)
soak_env = environment(gst_test_vars)
soak_env.set('GST_REGISTRY', meson.current_build_dir() / 'registry-bench_soak.bin')
benchmark('bench_soak', bench_soak, env : soak_env, depends : aamfaceswap_plugin, timeout : 1800)
test('bench_soak', bench_soak, args : ['20000', '4000'], env : soak_env, suite : 'bench',
  depends : aamfaceswap_plugin, timeout : 1800)
# An installed tree, moved after installing, still finds its models; the
# plugin's package, origin and release date (issue 11).
meson_exe = find_program('meson')
install_env = environment(gst_test_vars)
install_env.set('GST_REGISTRY', meson.current_build_dir() / 'registry-install.bin')
test('install_moved', bash,
  args : [files('test_install.sh'), meson_exe.full_path(), meson.project_build_root(), get_option('prefix'),
    plugins_install_dir, models_install_dir, get_option('package-name'), get_option('package-origin'),
    release_date],
  env : install_env, suite : 'gst', depends : aamfaceswap_plugin, timeout : 300, is_parallel : false)
# The element on camera, decoder and encoder formats: its own cost per format
# and the whole decode ! aamfaceswap ! x264enc pipeline with and without the
# conversions it once needed (prints figures; skips without the shared data).
bench_formats = executable('bench_formats', 'bench_formats.cpp', dependencies : gst_test_support_dep)
bench_formats_env = environment(gst_test_vars)
bench_formats_env.set('GST_REGISTRY', meson.current_build_dir() / 'registry-bench_formats.bin')
benchmark('bench_formats', bench_formats, env : bench_formats_env, depends : aamfaceswap_plugin, timeout : 1800)
# The suite's run measures each once (the benchmark three times: 6 minutes of CI).
test('bench_formats', bench_formats, args : ['1'], env : bench_formats_env, suite : 'bench', depends : aamfaceswap_plugin,
  timeout : 1800)
