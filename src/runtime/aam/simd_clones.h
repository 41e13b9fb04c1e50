// Functions compiled twice, for the x86-64 baseline and for AVX2, the one
// to run chosen at load time where the processor has AVX2 (GCC's function
// multi-versioning; elsewhere, and with other compilers, compiled once).
// For loops the compiler vectorises that gain from AVX2's wider lanes and
// byte shuffles; integer loops give the same results either way, and AVX2
// alone does not let GCC fuse multiplies and adds, so float loops do too.
#pragma once

#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
#define AAM_WITH_AVX2_CLONE __attribute__((target_clones("avx2", "default")))
#else
#define AAM_WITH_AVX2_CLONE
#endif
