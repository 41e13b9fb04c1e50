#include "aam/landmark_io.h"

#include <charconv>
#include <filesystem>
#include <cmath>
#include <fstream>
#include <sstream>
#include <vector>

#include "aam/scheme.h"

namespace aam {
namespace {

[[noreturn]] void fail(const std::string& path, const std::string& what) {
  throw LandmarkFileError(path + ": " + what);
}

// Far more points than any landmark scheme has.
constexpr double kMaxPoints = 100000;

// Landmark files are a few kilobytes; anything far larger is not one, and is
// refused before it is read.
constexpr std::uintmax_t kMaxLandmarkFileBytes = 1 << 20;

std::string read_text(const std::string& path) {
  std::error_code ec;
  const auto size = std::filesystem::file_size(path, ec);
  if (ec) fail(path, std::filesystem::is_directory(path, ec) ? "is a folder, not a landmark file"
                                                             : "cannot open landmark file");
  if (size > kMaxLandmarkFileBytes)
    fail(path, "is " + std::to_string(size) + " bytes, too large for a landmark file (at most " +
                   std::to_string(kMaxLandmarkFileBytes) + ")");
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(path, "cannot open landmark file");
  std::string text(static_cast<size_t>(size), '\0');
  if (size > 0 && !in.read(text.data(), static_cast<std::streamsize>(size))) fail(path, "read error");
  return text;
}

std::vector<std::string> split_lines(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    lines.push_back(line);
  }
  return lines;
}

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t");
  if (b == std::string::npos) return "";
  return s.substr(b, s.find_last_not_of(" \t") - b + 1);
}

bool parse_double(const std::string& token, double& value) {
  const char* begin = token.data();
  const char* end = begin + token.size();
  auto [ptr, ec] = std::from_chars(begin, end, value);
  return ec == std::errc() && ptr == end && std::isfinite(value);
}

// Shortest text that reads back to exactly `v`.
std::string format_double(double v) {
  char buf[64];
  auto [ptr, ec] = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, ec == std::errc() ? ptr : buf);
}

std::ofstream open_for_writing(const std::string& path) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) fail(path, "cannot write landmark file");
  return out;
}

void finish_writing(std::ofstream& out, const std::string& path) {
  out.flush();
  if (!out) fail(path, "write failed");
}

}  // namespace

double mean_point_distance(const Shape& a, const Shape& b) {
  return (a - b).rowwise().norm().mean();
}

Shape read_pts(const std::string& path, double origin) { return parse_pts(read_text(path), path, origin); }

Shape parse_pts(const std::string& text, const std::string& path, double origin) {
  const auto lines = split_lines(text);
  size_t i = 0;
  auto next_content = [&]() -> std::string {
    while (i < lines.size()) {
      std::string t = trim(lines[i++]);
      if (!t.empty()) return t;
    }
    return "";
  };
  std::string t = next_content();
  if (t.rfind("version:", 0) != 0) fail(path, "not a .pts file (expected 'version: 1' on the first line)");
  t = next_content();
  if (t.rfind("n_points:", 0) != 0) fail(path, "missing 'n_points:' header");
  double n_value = 0;
  if (!parse_double(trim(t.substr(9)), n_value) || n_value < 1 || n_value > kMaxPoints ||
      n_value != std::floor(n_value))
    fail(path, "invalid point count '" + trim(t.substr(9)) + "'");
  const int n = static_cast<int>(n_value);
  if (static_cast<size_t>(n) > lines.size() - i)
    fail(path, "declares " + std::to_string(n) + " points in a file of " + std::to_string(lines.size()) + " lines");
  if (next_content() != "{") fail(path, "missing '{' after the header");
  Shape shape(n, 2);
  for (int k = 0; k < n; ++k) {
    t = next_content();
    if (t == "}" || t.empty())
      fail(path, "expected " + std::to_string(n) + " points, found " + std::to_string(k));
    std::istringstream fields(t);
    std::string xs, ys, extra;
    fields >> xs >> ys;
    double x, y;
    if (!parse_double(xs, x) || !parse_double(ys, y) || (fields >> extra))
      fail(path, "point " + std::to_string(k) + ": cannot parse '" + t + "'");
    shape(k, 0) = x - origin;
    shape(k, 1) = y - origin;
    if (!std::isfinite(shape(k, 0)) || !std::isfinite(shape(k, 1)))
      fail(path, "point " + std::to_string(k) + " is out of range: '" + t + "'");
  }
  t = next_content();
  if (t != "}") fail(path, "expected '}' after " + std::to_string(n) + " points");
  return shape;
}

void write_pts(const std::string& path, const Shape& shape, double origin) {
  auto out = open_for_writing(path);
  out << "version: 1\nn_points: " << shape.rows() << "\n{\n";
  for (int k = 0; k < shape.rows(); ++k)
    out << format_double(shape(k, 0) + origin) << ' ' << format_double(shape(k, 1) + origin) << '\n';
  out << "}\n";
  finish_writing(out, path);
}

Shape read_asf(const std::string& path, int image_width, int image_height) {
  if (image_width <= 0 || image_height <= 0)
    fail(path, ".asf coordinates are relative: the image size is needed to read them");
  return parse_asf(read_text(path), path, image_width, image_height);
}

Shape parse_asf(const std::string& text, const std::string& path, int image_width, int image_height) {
  if (image_width <= 0 || image_height <= 0)
    fail(path, ".asf coordinates are relative: the image size is needed to read them");
  const auto lines = split_lines(text);
  int declared = -1;
  std::vector<double> xs, ys;
  for (const auto& raw : lines) {
    const std::string t = trim(raw);
    if (t.empty() || t[0] == '#') continue;
    std::istringstream fields(t);
    std::vector<std::string> tokens;
    for (std::string tok; fields >> tok;) tokens.push_back(tok);
    double v;
    if (tokens.size() == 1 && declared < 0 && parse_double(tokens[0], v)) {
      // Checked as a double: converting one beyond int's range is undefined.
      if (!(v >= 1 && v <= kMaxPoints) || v != std::floor(v)) fail(path, "invalid point count '" + tokens[0] + "'");
      declared = static_cast<int>(v);
    } else if (tokens.size() >= 7 && declared >= 0) {  // later files add user columns
      double x, y, index;
      if (!parse_double(tokens[2], x) || !parse_double(tokens[3], y) || !parse_double(tokens[4], index))
        fail(path, "cannot parse point line '" + t + "'");
      if (index != static_cast<double>(xs.size()))
        fail(path, "points out of order at '" + t + "'");
      if (xs.size() == static_cast<size_t>(declared))
        fail(path, "holds more than the " + std::to_string(declared) + " points it declares");
      if (!std::isfinite(x * image_width) || !std::isfinite(y * image_height))
        fail(path, "point out of range at '" + t + "'");
      xs.push_back(x * image_width);
      ys.push_back(y * image_height);
    } else if (tokens.size() == 1 && declared >= 0 && xs.size() == static_cast<size_t>(declared)) {
      // the host image name that closes the file
    } else {
      fail(path, "unexpected line '" + t + "'");
    }
  }
  if (declared < 0) fail(path, "not an .asf file (no point count)");
  if (xs.size() != static_cast<size_t>(declared))
    fail(path, "declares " + std::to_string(declared) + " points, holds " + std::to_string(xs.size()));
  Shape shape(declared, 2);
  for (int k = 0; k < declared; ++k) shape(k, 0) = xs[k], shape(k, 1) = ys[k];
  return shape;
}

void write_asf(const std::string& path, const Shape& shape, const LandmarkScheme& scheme,
               int image_width, int image_height, const std::string& host_image) {
  if (image_width <= 0 || image_height <= 0)
    fail(path, ".asf coordinates are relative: the image size is needed to write them");
  if (shape.rows() != scheme.point_count)
    fail(path, "shape has " + std::to_string(shape.rows()) + " points, scheme " + scheme.name + " has " +
                   std::to_string(scheme.point_count));
  // Path number, type and neighbours of every point, from the scheme's groups.
  std::vector<int> path_of(shape.rows(), 0), from(shape.rows()), to(shape.rows()), type(shape.rows(), 4);
  for (int i = 0; i < shape.rows(); ++i) from[i] = to[i] = i;
  for (size_t g = 0; g < scheme.groups.size(); ++g) {
    const auto& pts = scheme.groups[g].points;
    const int n = static_cast<int>(pts.size());
    for (int k = 0; k < n; ++k) {
      const int i = pts[k];
      path_of[i] = static_cast<int>(g);
      type[i] = scheme.groups[g].closed ? 0 : 4;
      from[i] = k > 0 ? pts[k - 1] : (scheme.groups[g].closed ? pts[n - 1] : i);
      to[i] = k + 1 < n ? pts[k + 1] : (scheme.groups[g].closed ? pts[0] : i);
    }
  }
  auto out = open_for_writing(path);
  out << "# AAM Shape File written by aamfaceswap\n#\n# number of model points\n#\n" << shape.rows()
      << "\n\n#\n# model points\n#\n"
      << "# format: <path#> <type> <x rel.> <y rel.> <point#> <connects from> <connects to>\n#\n";
  for (int i = 0; i < shape.rows(); ++i)
    out << path_of[i] << " \t" << type[i] << " \t" << format_double(shape(i, 0) / image_width) << " \t"
        << format_double(shape(i, 1) / image_height) << " \t" << i << " \t" << from[i] << " \t" << to[i]
        << '\n';
  out << "\n#\n# host image\n#\n" << (host_image.empty() ? "unknown" : host_image) << '\n';
  finish_writing(out, path);
}

Shape read_landmarks(const std::string& path, const LandmarkScheme& scheme, int image_width,
                     int image_height) {
  const bool asf = path.size() >= 4 && path.compare(path.size() - 4, 4, ".asf") == 0;
  Shape shape = asf ? read_asf(path, image_width, image_height) : read_pts(path, scheme.file_origin);
  if (shape.rows() != scheme.point_count)
    fail(path, "holds " + std::to_string(shape.rows()) + " points; scheme " + scheme.name + " has " +
                   std::to_string(scheme.point_count));
  return shape;
}

void write_landmarks(const std::string& path, const Shape& shape, const LandmarkScheme& scheme,
                     int image_width, int image_height) {
  if (scheme.file_format == PointFileFormat::Asf)
    write_asf(path, shape, scheme, image_width, image_height);
  else
    write_pts(path, shape, scheme.file_origin);
}

}  // namespace aam
