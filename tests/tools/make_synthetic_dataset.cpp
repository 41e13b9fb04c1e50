// Writes synthetic annotated face images for the command-line tests:
//   make_synthetic_dataset DIR COUNT [SEED]
#include <cstdlib>
#include <iostream>

#include "test_support.h"

int main(int argc, char** argv) {
  if (argc < 3) {
    std::cerr << "usage: make_synthetic_dataset DIR COUNT [SEED]\n";
    return 2;
  }
  const int count = std::atoi(argv[2]);
  const unsigned seed = argc > 3 ? static_cast<unsigned>(std::atoi(argv[3])) : 1u;
  testing_support::write_synthetic_dataset(argv[1], count, seed);
  return 0;
}
