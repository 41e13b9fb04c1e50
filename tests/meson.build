gtest_dep = dependency('gtest', main : true, required : get_option('tests'))
gtest_nomain_dep = dependency('gtest', main : false, required : get_option('tests'))
if not gtest_dep.found()
  subdir_done()
endif

test_env = environment()
test_env.set('AAM_SHARED_DATA', shared_data_dir)
test_env.set('AAMTOOL', aamtool.full_path())
test_env.set('AAM_SOURCE_ROOT', meson.project_source_root())
test_env.set('AAM_BUILD_ROOT', meson.project_build_root())
# The CNN face detector's network is found as at run time: $AAM_DETECTOR_DIR
# if set when the tests run, else the asset cache that scripts/fetch-asset.sh
# fills (scripts/test.sh fetches it). Tests that need it skip without it.

test_support = static_library('test_support', 'support/test_support.cpp', 'support/data_sets.cpp',
  'support/synthetic_world.cpp', 'support/compositions.cpp',
  dependencies : [aamtraining_dep, gtest_nomain_dep])
test_support_dep = declare_dependency(link_with : test_support,
  include_directories : include_directories('support'),
  dependencies : [aamtraining_dep])

# A picture with a shipped model's mean face in it (the generic model finds it).
render_face = executable('render_face', 'tools/render_face.cpp', dependencies : [test_support_dep, gtest_nomain_dep])
test_env.set('RENDER_FACE', render_face.full_path())
test_env.set('AAMFACESWAP_MODEL_DIR', models_source_dir)

make_synthetic_dataset = executable('make_synthetic_dataset', 'tools/make_synthetic_dataset.cpp',
  dependencies : [test_support_dep, gtest_nomain_dep])
test_env.set('MAKE_SYNTHETIC_DATASET', make_synthetic_dataset.full_path())
# Experiments with the fitting features and training on HELEN (not a test).
fit_experiment = executable('fit_experiment', 'tools/fit_experiment.cpp',
  dependencies : [test_support_dep, gtest_nomain_dep])

# The judge of identity removal: a face recogniser the project did not write
# (ONNX networks from npm, read by OpenCV's dnn module). OpenCV only, none of
# the project's code, so that it sees what a user of the output sees.
identity_judge = executable('identity_judge', 'tools/identity_judge.cpp', dependencies : [opencv_dep])
test_env.set('IDENTITY_JUDGE', identity_judge.full_path())
# Crafted model files with valid checksums (docs/reliability.md).
write_hostile_model = executable('write_hostile_model', 'tools/write_hostile_model.cpp',
  dependencies : [test_support_dep, gtest_nomain_dep])
test_env.set('WRITE_HOSTILE_MODEL', write_hostile_model.full_path())

# Unit tests: no shared data needed.
foreach name : ['landmarks', 'similarity', 'pca', 'warp', 'model', 'model_io', 'tracking', 'face_tracks', 'transfer',
    'compositor', 'conceal', 'face_swap', 'detection', 'image_view', 'enrolment', 'photo_enrolment', 'fitter_training',
    'eyelids', 'eye_texture']
  exe = executable('test_' + name, 'unit/test_' + name + '.cpp',
    dependencies : [test_support_dep, gtest_dep, zlib_dep])
  test(name, exe, env : test_env, suite : 'unit', timeout : 120)
endforeach

bash = find_program('bash')
test('aamtool_cli', bash, args : [files('cli/test_aamtool_cli.sh')], env : test_env, suite : 'cli',
  depends : [aamtool, make_synthetic_dataset, render_face, write_hostile_model], timeout : 120)
test('enroll_cli', bash, args : [files('cli/test_enroll_cli.sh')], env : test_env, suite : 'cli',
  depends : [aamtool, render_face], timeout : 300)

# The layers of docs/architecture.md, and the plugin's link (its path given).
layers_args = [files('cli/test_layers.sh')]
if build_plugin
  layers_args += aamfaceswap_plugin.full_path()
endif
test('layers', bash, args : layers_args, env : test_env, suite : 'cli')

if build_plugin
  test('run_script', bash, args : [files('cli/test_run_script.sh')], env : test_env, suite : 'cli',
    depends : [aamtool, render_face, aamfaceswap_plugin], timeout : 300)
endif

# Data tests: skip (exit 77) when ../shared/data is absent.
foreach name : ['training', 'tracking', 'multi_face', 'detection', 'paste_gate']
  exe = executable('data_' + name, 'data/test_' + name + '.cpp',
    dependencies : [test_support_dep, gtest_nomain_dep])
  test('data_' + name, exe, env : test_env, suite : 'data', timeout : 600)
endforeach
test('models_reproduce', bash, args : [files('cli/test_models_reproduce.sh')], env : test_env, suite : 'data',
  depends : [aamtool], timeout : 600)
test('aamtool_cli_data', bash, args : [files('cli/test_aamtool_data.sh')], env : test_env, suite : 'data',
  depends : [aamtool], timeout : 600)
test('enroll_data', bash, args : [files('cli/test_enroll_data.sh')], env : test_env, suite : 'data',
  depends : [aamtool], timeout : 600)
test('eyelids_data', bash, args : [files('cli/test_eyelids_data.sh')], env : test_env, suite : 'data',
  depends : [aamtool], timeout : 300)
test('identity_judge', bash, args : [files('cli/test_identity_judge.sh')], env : test_env, suite : 'data',
  depends : [aamtool, identity_judge], timeout : 300)

if build_plugin
  subdir('gst')
endif

# Benchmarks: print figures, never fail on speed. Skip without the shared data.
foreach name : ['tracking', 'transfer', 'multi_face', 'detection']
  exe = executable('bench_' + name, 'bench/bench_' + name + '.cpp',
    dependencies : [test_support_dep, gtest_nomain_dep])
  benchmark('bench_' + name, exe, env : test_env, timeout : 1200)
  # In the test suite they share the machine with other tests (CI time), so
  # the times they print there are rough; `meson test --benchmark` runs them
  # alone, and that is where the figures of docs/results.md come from.
  test('bench_' + name, exe, env : test_env, suite : 'bench', timeout : 1200)
endforeach
# Identity removal: how many swapped faces a face recogniser still matches to their input.
benchmark('bench_identity', bash, args : [files('bench/bench_identity.sh')], env : test_env,
  depends : [aamtool, identity_judge], timeout : 3600)
# It measures identity, not time: in the suite it shares the machine with other tests.
test('bench_identity', bash, args : [files('bench/bench_identity.sh')], env : test_env, suite : 'bench',
  depends : [aamtool, identity_judge], timeout : 3600)
# Enrolment time on one core (aamtool enroll --threads 1 under taskset); in
# the suite it shares the machine (its times there are rough, as above).
benchmark('bench_enroll', bash, args : [files('bench/bench_enroll.sh')], env : test_env,
  depends : [aamtool], timeout : 1200)
test('bench_enroll', bash, args : [files('bench/bench_enroll.sh')], env : test_env, suite : 'bench',
  depends : [aamtool], timeout : 1200)
# Benchmarks that judge expression by dlib's landmarks on the output use
# dlib-label when the build has it (and say so when it has not).
dlib_judge = dlib_dep.found() ? [dlib_label] : []
# Enrolled targets: identity (face recogniser) and expression (dlib) of the output.
enrolled_depends = [aamtool, identity_judge] + dlib_judge
# A benchmark only (meson test --benchmark): ten minutes of a core, which in
# the test suite pushed CI past the point where its sanitizer pass may start.
benchmark('bench_enrolled', bash, args : [files('bench/bench_enrolled.sh')], env : test_env,
  depends : enrolled_depends, timeout : 1800)
# Expression fidelity judged by dlib on the output (issue 14): mouth and eyes per alpha.
expression_depends = [aamtool] + dlib_judge
# A benchmark only, as bench_enrolled.
benchmark('bench_expression', bash, args : [files('bench/bench_expression.sh')], env : test_env,
  depends : expression_depends, timeout : 1800)
# Its eyes, with and without the target's eye textures (under a minute): a test.
test('eye_textures_data', bash, args : [files('cli/test_eye_textures_data.sh')], env : test_env, suite : 'data',
  depends : expression_depends, timeout : 600)

# libFuzzer targets (-Dfuzzing=true): suite 'fuzz', run apart by .ci/run.
if get_option('fuzzing')
  subdir('fuzz')
endif
