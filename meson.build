project('aamfaceswap', 'cpp',
  version : '0.1.0',
  license : 'LGPL-2.1-or-later',
  meson_version : '>= 0.63',
  default_options : [
    'cpp_std=c++17',
    'warning_level=2',
    'buildtype=release',
    'b_ndebug=if-release',
  ])

# The date of the release that `version` names (ISO 8601): what the plugin
# reports as its release date. Changed together with the version.
release_date = '2026-12-15'

cpp = meson.get_compiler('cpp')
if get_option('fuzzing')
  # Coverage for libFuzzer in every source; only tests/fuzz links its main.
  if cpp.get_id() != 'clang'
    error('-Dfuzzing=true needs clang and libFuzzer: CXX=clang++ meson setup ... (Debian: clang, libclang-rt-dev)')
  endif
  add_project_arguments('-fsanitize=fuzzer-no-link',
    '-fsanitize-coverage-ignorelist=' + meson.project_source_root() / 'tests' / 'fuzz' / 'coverage-ignore.txt',
    language : 'cpp')
endif
# GCC 12 reports false positives inside Eigen's fixed-size SVD.
add_project_arguments(cpp.get_supported_arguments('-Wno-maybe-uninitialized'), language : 'cpp')
# Floating-point exception flags are never read, so a branch-free choice
# between two computed values may be made in SIMD lanes (the gradient
# features' angle loop, fitter.cpp). Values are unchanged: this allows no
# reassociation and no other rounding.
add_project_arguments(cpp.get_supported_arguments('-fno-trapping-math'), language : 'cpp')

gst_req = '>= 1.20'
gst_dep = dependency('gstreamer-1.0', version : gst_req)
gst_base_dep = dependency('gstreamer-base-1.0', version : gst_req)
gst_video_dep = dependency('gstreamer-video-1.0', version : gst_req)
gst_controller_dep = dependency('gstreamer-controller-1.0', version : gst_req)
glib_dep = dependency('glib-2.0', version : '>= 2.64')
opencv_dep = dependency('opencv4', version : '>= 4.2', include_type : 'system')
eigen_dep = dependency('eigen3', version : '>= 3.3', include_type : 'system')
thread_dep = dependency('threads')
# Optional: dlib's HOG face detector (a measured detector candidate) and the
# labeller models/build-models.sh uses (Debian libdlib-dev).
dlib_dep = dependency('dlib-1', required : get_option('dlib'))

# Where the shipped models are installed and where the element looks for them.
models_install_dir = get_option('datadir') / 'aamfaceswap' / 'models'
models_full_dir = get_option('prefix') / models_install_dir
# Where an installed face detector network is looked for last (after
# $AAM_DETECTOR_DIR and the asset cache); nothing is installed there by the
# build, the network is fetched by scripts/fetch-asset.sh.
detector_install_dir = get_option('prefix') / get_option('datadir') / 'aamfaceswap' / 'detectors'

# The shared face data used by the data-dependent tests and benchmarks. Tests
# skip with a message when it is absent.
shared_data_dir = get_option('shared_data')
if shared_data_dir == ''
  shared_data_dir = meson.project_source_root() / '..' / 'shared' / 'data'
endif

subdir('src')
build_plugin = not get_option('plugin').disabled()
if build_plugin
  subdir('gst')
endif
subdir('models')
if get_option('tests').allowed()
  subdir('tests')
endif
