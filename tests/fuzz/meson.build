# libFuzzer targets (meson -Dfuzzing=true, with clang: see docs/reliability.md).
# Every source of the project is built with -fsanitize=fuzzer-no-link (top
# meson.build) for coverage; these link libFuzzer's main. Each runs as a test
# of suite 'fuzz' for 60 s on a seed corpus written by make_fuzz_seeds.
fuzz_link_args = ['-fsanitize=fuzzer']
fuzz_repair = static_library('fuzz_repair', 'model_repair.cpp', dependencies : aamtraining_dep)

make_fuzz_seeds = executable('make_fuzz_seeds', 'make_fuzz_seeds.cpp',
  dependencies : [test_support_dep, gtest_nomain_dep])

fuzz_targets = {
  'fuzz_model' : {'source' : 'fuzz_model.cpp', 'args' : [], 'seeds' : 'model'},
  'fuzz_model_repaired' : {'source' : 'fuzz_model.cpp', 'args' : ['-DAAM_FUZZ_REPAIR'], 'seeds' : 'model'},
  'fuzz_pts' : {'source' : 'fuzz_landmarks.cpp', 'args' : [], 'seeds' : 'pts'},
  'fuzz_asf' : {'source' : 'fuzz_landmarks.cpp', 'args' : ['-DAAM_FUZZ_ASF'], 'seeds' : 'asf'},
}
fuzz_seconds = get_option('fuzz_seconds').to_string()
fuzz_env = environment()
fuzz_env.set('AAMFACESWAP_MODEL_DIR', models_source_dir)
fuzz_env.set('AAM_FUZZ_ARTIFACTS', meson.current_build_dir() / 'artifacts')
foreach name, t : fuzz_targets
  exe = executable(name, t['source'], cpp_args : t['args'], link_args : fuzz_link_args,
    link_with : fuzz_repair, dependencies : aamtraining_dep)
  test(name, bash, args : [files('run_fuzz.sh'), exe, make_fuzz_seeds, t['seeds'], fuzz_seconds],
    env : fuzz_env, suite : 'fuzz', depends : [exe, make_fuzz_seeds], timeout : get_option('fuzz_seconds') + 240)
endforeach
