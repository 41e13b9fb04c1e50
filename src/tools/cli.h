// Command-line parsing and terminal output shared by the aamtool subcommands.
#pragma once

#include <map>
#include <mutex>
#include <stdexcept>
#include <string>
#include <vector>

namespace aamtool {

// A mistake in how the command was called: reported with a hint to --help,
// exit status 2.
class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct OptionSpec {
  std::string name;        // without the leading "--"
  std::string value_name;  // empty for a flag
  std::string help;
  bool repeatable = false;  // may be given several times (get_all)
};

class CommandLine {
 public:
  CommandLine(std::string command, std::string synopsis, std::string description, std::vector<OptionSpec> options);

  // Parses argv after the subcommand name. Returns false when --help was
  // asked for (the help text is then already printed). Throws UsageError.
  bool parse(int argc, char** argv);

  bool has(const std::string& name) const { return values_.count(name) > 0; }
  std::string get(const std::string& name, const std::string& fallback = "") const;
  // Every value of a repeatable option, in the order given.
  std::vector<std::string> get_all(const std::string& name) const;
  std::string require(const std::string& name) const;
  int get_int(const std::string& name, int fallback, int min, int max) const;
  double get_double(const std::string& name, double fallback, double min, double max) const;
  // A comma-separated list of numbers, each in [min, max].
  std::vector<double> get_number_list(const std::string& name, double min, double max) const;
  const std::vector<std::string>& positional() const { return positional_; }
  // Throws UsageError naming the first argument that is not an option.
  void reject_positional() const;
  std::string help() const;

 private:
  std::string command_, synopsis_, description_;
  std::vector<OptionSpec> options_;
  std::map<std::string, std::string> values_;  // the last value of each option
  std::map<std::string, std::vector<std::string>> all_values_;
  std::vector<std::string> positional_;
};

// A number as help text shows a default: as short as it can be ("0.6", "1e-05").
std::string number_text(double v);

// Progress on stderr, redrawn in place, only when stderr is a terminal.
class Progress {
 public:
  explicit Progress(bool enabled);
  void update(const std::string& stage, int done, int total);
  void finish();

 private:
  bool enabled_;
  bool dirty_ = false;
  std::mutex mutex_;
};

std::string human_bytes(double bytes);

}  // namespace aamtool
