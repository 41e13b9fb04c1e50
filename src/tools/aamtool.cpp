// aamtool: train, inspect and use Active Appearance Models from the command line.
#include <cstring>
#include <exception>
#include <iostream>

#include "aam/version.h"
#include "cli.h"
#include "commands.h"

namespace {

struct Subcommand {
  const char* name;
  int (*run)(int, char**);
  const char* summary;
};

const Subcommand kSubcommands[] = {
    {"train", aamtool::cmd_train, "train a model from annotated images"},
    {"enroll", aamtool::cmd_enroll, "make a person's model from a plain video or photos of them"},
    {"inspect", aamtool::cmd_inspect, "print a model's facts and render its modes"},
    {"track", aamtool::cmd_track, "track a face through a video or images, write landmarks"},
    {"eval", aamtool::cmd_eval, "track and compare with ground-truth landmarks"},
    {"swap", aamtool::cmd_swap, "face swap or expression transfer over a video or images"},
    {"montage", aamtool::cmd_montage, "arrange pictures in a captioned grid (for figures)"},
};

void print_usage(std::ostream& out) {
  out << "Usage: aamtool <command> [options]\n\nCommands:\n";
  for (const auto& c : kSubcommands) out << "  " << c.name << std::string(10 - std::strlen(c.name), ' ') << c.summary << "\n";
  out << "\n'aamtool <command> --help' describes a command's options.\n";
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    print_usage(std::cerr);
    return 2;
  }
  const std::string name = argv[1];
  if (name == "--help" || name == "-h" || name == "help") {
    print_usage(std::cout);
    return 0;
  }
  if (name == "--version") {
    std::cout << "aamtool " << AAM_VERSION << "\n";
    return 0;
  }
  for (const auto& c : kSubcommands) {
    if (name != c.name) continue;
    try {
      return c.run(argc - 2, argv + 2);
    } catch (const aamtool::UsageError& e) {
      std::cerr << "aamtool " << name << ": " << e.what() << "\n(see 'aamtool " << name << " --help')\n";
      return 2;
    } catch (const std::exception& e) {
      std::cerr << "aamtool " << name << ": error: " << e.what() << "\n";
      return 1;
    }
  }
  std::cerr << "aamtool: unknown command '" << name << "'\n\n";
  print_usage(std::cerr);
  return 2;
}
