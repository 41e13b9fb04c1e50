# Two libraries, in two folders, each keeping the `aam/` include prefix:
#
#   runtime/aam/   libaamruntime: models and their files, fitting and
#                  tracking, detection, transfer, compositing, the multi-face
#                  swapper. What the plugin links, and all it links.
#   training/aam/  libaamtraining, on top of the runtime: datasets and
#                  landmark files, PCA and model building, fitting training,
#                  the training pipeline, enrolment.
#
# The direction is checked by tests/cli/test_layers.sh: nothing in runtime/
# includes a training header, and neither includes GStreamer or tools/.
# aam/version.h is generated into the build tree's runtime/aam/.
subdir('runtime/aam')

zlib_dep = dependency('zlib')

aamruntime_sources = files(
  'runtime/aam/cnn_detector.cpp',
  'runtime/aam/compositor.cpp',
  'runtime/aam/conceal.cpp',
  'runtime/aam/detection_feed.cpp',
  'runtime/aam/detector.cpp',
  'runtime/aam/eye_texture.cpp',
  'runtime/aam/eyelids.cpp',
  'runtime/aam/face_swap.cpp',
  'runtime/aam/face_tracks.cpp',
  'runtime/aam/fitter.cpp',
  'runtime/aam/identity_baseline.cpp',
  'runtime/aam/image_view.cpp',
  'runtime/aam/model.cpp',
  'runtime/aam/model_io.cpp',
  'runtime/aam/quantised_matrix.cpp',
  'runtime/aam/scheme.cpp',
  'runtime/aam/similarity.cpp',
  'runtime/aam/swap_setup.cpp',
  'runtime/aam/texture_frame.cpp',
  'runtime/aam/tracker.cpp',
  'runtime/aam/transfer.cpp',
  'runtime/aam/warp.cpp',
  'runtime/aam/working_image.cpp',
)

aamruntime_deps = [opencv_dep, eigen_dep, thread_dep, zlib_dep]
if dlib_dep.found()
  aamruntime_sources += files('runtime/aam/hog_detector.cpp')
  aamruntime_deps += dlib_dep
endif

aamruntime_inc = include_directories('runtime')

# Static and position-independent: linked into the GStreamer plugin, aamtool
# and the tests alike.
# -fopenmp-simd: the `omp simd` loops of quantised_matrix.cpp (no OpenMP
# runtime): a float sum the compiler may vectorise in any order.
aamruntime = static_library('aamruntime', aamruntime_sources, version_h,
  include_directories : aamruntime_inc,
  dependencies : aamruntime_deps,
  cpp_args : meson.get_compiler('cpp').get_supported_arguments('-fopenmp-simd'),
  pic : true)

aamruntime_dep = declare_dependency(
  link_with : aamruntime,
  include_directories : aamruntime_inc,
  dependencies : aamruntime_deps,
  sources : version_h)

aamtraining_sources = files(
  'training/aam/dataset.cpp',
  'training/aam/enrolment.cpp',
  'training/aam/eye_texture_training.cpp',
  'training/aam/eyelid_training.cpp',
  'training/aam/fitter_training.cpp',
  'training/aam/landmark_io.cpp',
  'training/aam/model_builder.cpp',
  'training/aam/pca.cpp',
  'training/aam/photo_enrolment.cpp',
  'training/aam/training_pipeline.cpp',
)

aamtraining_inc = include_directories('training')

aamtraining = static_library('aamtraining', aamtraining_sources,
  include_directories : aamtraining_inc,
  dependencies : aamruntime_dep,
  pic : true)

# The training library and the runtime under it: what aamtool, the model
# scripts' tools and the tests link.
aamtraining_dep = declare_dependency(
  link_with : aamtraining,
  include_directories : aamtraining_inc,
  dependencies : aamruntime_dep)

aamtool = executable('aamtool', files('tools/aamtool.cpp', 'tools/cli.cpp', 'tools/frames.cpp', 'tools/cmd_train.cpp',
  'tools/cmd_inspect.cpp', 'tools/cmd_track.cpp', 'tools/cmd_swap.cpp',
  'tools/cmd_montage.cpp', 'tools/cmd_enroll.cpp', 'tools/pictures.cpp',
  'tools/render.cpp'),
  dependencies : aamtraining_dep,
  # Where enroll looks for the shipped generic model: installed, or in this
  # source tree (aamtool run from its build tree).
  cpp_args : ['-DAAMTOOL_INSTALLED_MODELS_DIR="' + models_full_dir + '"',
              '-DAAMTOOL_SOURCE_MODELS_DIR="' + meson.project_source_root() / 'models' + '"'],
  install : true)
