#include "cli.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <sstream>
#include <unistd.h>

namespace aamtool {

CommandLine::CommandLine(std::string command, std::string synopsis, std::string description,
                         std::vector<OptionSpec> options)
    : command_(std::move(command)),
      synopsis_(std::move(synopsis)),
      description_(std::move(description)),
      options_(std::move(options)) {
  options_.push_back({"help", "", "show this help and exit"});
}

bool CommandLine::parse(int argc, char** argv) {
  for (int i = 0; i < argc; ++i) {
    std::string arg = argv[i];
    if (arg == "-h" || arg == "--help") {
      std::cout << help();
      return false;
    }
    if (arg.rfind("--", 0) != 0 || arg == "--") {
      positional_.push_back(arg);
      continue;
    }
    std::string name = arg.substr(2), value;
    const auto eq = name.find('=');
    const bool inline_value = eq != std::string::npos;
    if (inline_value) value = name.substr(eq + 1), name = name.substr(0, eq);
    const OptionSpec* spec = nullptr;
    for (const auto& o : options_)
      if (o.name == name) spec = &o;
    if (!spec) throw UsageError("unknown option --" + name);
    if (spec->value_name.empty()) {
      if (inline_value) throw UsageError("--" + name + " takes no value");
      values_[name] = "1";
      continue;
    }
    if (!inline_value) {
      if (i + 1 >= argc) throw UsageError("--" + name + " needs a value (" + spec->value_name + ")");
      value = argv[++i];
    }
    if (values_.count(name) && !spec->repeatable) throw UsageError("--" + name + " given twice");
    values_[name] = value;
    all_values_[name].push_back(value);
  }
  return true;
}

std::string number_text(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

std::vector<std::string> CommandLine::get_all(const std::string& name) const {
  auto it = all_values_.find(name);
  return it == all_values_.end() ? std::vector<std::string>() : it->second;
}

void CommandLine::reject_positional() const {
  if (!positional_.empty()) throw UsageError("unexpected argument '" + positional_[0] + "'");
}

std::string CommandLine::get(const std::string& name, const std::string& fallback) const {
  auto it = values_.find(name);
  return it == values_.end() ? fallback : it->second;
}

std::string CommandLine::require(const std::string& name) const {
  auto it = values_.find(name);
  if (it == values_.end() || it->second.empty()) throw UsageError("--" + name + " is required");
  return it->second;
}

int CommandLine::get_int(const std::string& name, int fallback, int min, int max) const {
  if (!has(name)) return fallback;
  const std::string v = get(name);
  char* end = nullptr;
  const long x = std::strtol(v.c_str(), &end, 10);
  if (v.empty() || *end != '\0' || x < min || x > max)
    throw UsageError("--" + name + " must be a whole number from " + std::to_string(min) + " to " +
                     std::to_string(max) + " (got '" + v + "')");
  return static_cast<int>(x);
}

double CommandLine::get_double(const std::string& name, double fallback, double min, double max) const {
  if (!has(name)) return fallback;
  const std::string v = get(name);
  char* end = nullptr;
  const double x = std::strtod(v.c_str(), &end);
  if (v.empty() || *end != '\0' || !std::isfinite(x) || x < min || x > max) {
    std::ostringstream msg;
    msg << "--" << name << " must be a number from " << min << " to " << max << " (got '" << v << "')";
    throw UsageError(msg.str());
  }
  return x;
}

std::vector<double> CommandLine::get_number_list(const std::string& name, double min, double max) const {
  std::vector<double> out;
  const std::string text = get(name);
  std::stringstream list(text);
  for (std::string item; std::getline(list, item, ',');) {
    char* end = nullptr;
    const double x = std::strtod(item.c_str(), &end);
    if (item.empty() || *end != '\0' || !std::isfinite(x) || x < min || x > max) {
      std::ostringstream msg;
      msg << "--" << name << " must be a comma-separated list of numbers from " << min << " to " << max << " (got '"
          << text << "')";
      throw UsageError(msg.str());
    }
    out.push_back(x);
  }
  if (out.empty()) throw UsageError("--" + name + " needs at least one number");
  return out;
}

std::string CommandLine::help() const {
  std::ostringstream out;
  out << "Usage: aamtool " << command_ << " " << synopsis_ << "\n\n" << description_ << "\n\nOptions:\n";
  for (const auto& o : options_) {
    std::string left = "  --" + o.name + (o.value_name.empty() ? "" : " " + o.value_name);
    out << left;
    if (left.size() < 28)
      out << std::string(28 - left.size(), ' ');
    else
      out << "\n" << std::string(28, ' ');
    // Later lines of a long help text line up under its first.
    for (char c : o.help) out << c << (c == '\n' ? std::string(28, ' ') : "");
    out << "\n";
  }
  return out.str();
}

Progress::Progress(bool enabled) : enabled_(enabled && ::isatty(2)) {}

void Progress::update(const std::string& stage, int done, int total) {
  if (!enabled_) return;
  std::lock_guard<std::mutex> lock(mutex_);
  std::fprintf(stderr, "\r\033[K  %s %d/%d", stage.c_str(), done, total);
  std::fflush(stderr);
  dirty_ = true;
}

void Progress::finish() {
  if (enabled_ && dirty_) std::fprintf(stderr, "\r\033[K");
  dirty_ = false;
}

std::string human_bytes(double bytes) {
  char buf[32];
  if (bytes >= 1 << 20)
    std::snprintf(buf, sizeof buf, "%.1f MB", bytes / (1 << 20));
  else if (bytes >= 1 << 10)
    std::snprintf(buf, sizeof buf, "%.1f kB", bytes / (1 << 10));
  else
    std::snprintf(buf, sizeof buf, "%.0f B", bytes);
  return buf;
}

}  // namespace aamtool
