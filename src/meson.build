# aam/version.h is generated into the build tree's src/aam/.
subdir('aam')

zlib_dep = dependency('zlib')

aamcore_sources = files(
  'aam/compositor.cpp',
  'aam/conceal.cpp',
  'aam/dataset.cpp',
  'aam/cnn_detector.cpp',
  'aam/detection_feed.cpp',
  'aam/detector.cpp',
  'aam/enrolment.cpp',
  'aam/face_tracks.cpp',
  'aam/face_swap.cpp',
  'aam/identity_baseline.cpp',
  'aam/fitter.cpp',
  'aam/fitter_training.cpp',
  'aam/image_view.cpp',
  'aam/landmark_io.cpp',
  'aam/model.cpp',
  'aam/model_builder.cpp',
  'aam/model_io.cpp',
  'aam/photo_enrolment.cpp',
  'aam/pca.cpp',
  'aam/render.cpp',
  'aam/scheme.cpp',
  'aam/similarity.cpp',
  'aam/swap_setup.cpp',
  'aam/texture_frame.cpp',
  'aam/tracker.cpp',
  'aam/training_pipeline.cpp',
  'aam/transfer.cpp',
  'aam/warp.cpp',
  'aam/working_image.cpp',
)

aamcore_deps = [opencv_dep, eigen_dep, thread_dep, zlib_dep]
if dlib_dep.found()
  aamcore_sources += files('aam/hog_detector.cpp')
  aamcore_deps += dlib_dep
endif

aamcore_inc = include_directories('.')

# Static and position-independent: linked into aamtool, the tests and the
# GStreamer plugin alike.
aamcore = static_library('aamcore', aamcore_sources, version_h,
  include_directories : aamcore_inc,
  dependencies : aamcore_deps,
  pic : true)

aamcore_dep = declare_dependency(
  link_with : aamcore,
  include_directories : aamcore_inc,
  dependencies : aamcore_deps,
  sources : version_h)

aamtool = executable('aamtool', files('tools/aamtool.cpp', 'tools/cli.cpp', 'tools/frames.cpp', 'tools/cmd_train.cpp',
  'tools/cmd_inspect.cpp', 'tools/cmd_track.cpp', 'tools/cmd_swap.cpp',
  'tools/cmd_montage.cpp', 'tools/cmd_enroll.cpp', 'tools/pictures.cpp'),
  dependencies : aamcore_dep,
  # Where enroll looks for the shipped generic model: installed, or in this
  # source tree (aamtool run from its build tree).
  cpp_args : ['-DAAMTOOL_INSTALLED_MODELS_DIR="' + models_full_dir + '"',
              '-DAAMTOOL_SOURCE_MODELS_DIR="' + meson.project_source_root() / 'models' + '"'],
  install : true)
