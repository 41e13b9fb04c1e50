#include "aam/scheme.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>
#include <stdexcept>

namespace aam {
namespace {

std::vector<int> range(int first, int last_inclusive) {
  std::vector<int> v(last_inclusive - first + 1);
  std::iota(v.begin(), v.end(), first);
  return v;
}

std::vector<int> concat(std::initializer_list<std::vector<int>> parts) {
  std::vector<int> out;
  for (const auto& p : parts) out.insert(out.end(), p.begin(), p.end());
  return out;
}

std::vector<int> reversed(std::vector<int> v) { return {v.rbegin(), v.rend()}; }

// Every point gets "<group>.<index in group>"; `special` overrides the names of
// the points later stages refer to.
void name_points(LandmarkScheme& s, const std::map<int, std::string>& special) {
  s.point_names.assign(s.point_count, "");
  for (const auto& g : s.groups)
    for (size_t k = 0; k < g.points.size(); ++k)
      if (s.point_names[g.points[k]].empty())
        s.point_names[g.points[k]] = g.name + "." + std::to_string(k);
  for (const auto& [i, n] : special) s.point_names[i] = n;
  for (int i = 0; i < s.point_count; ++i)
    if (s.point_names[i].empty()) throw std::logic_error("scheme " + s.name + ": unnamed point");
}

void check(const LandmarkScheme& s) {
  auto in_range = [&](int i) { return i >= 0 && i < s.point_count; };
  if ((int)s.default_weights.size() != s.point_count || (int)s.mirror.size() != s.point_count)
    throw std::logic_error("scheme " + s.name + ": per-point tables have the wrong length");
  for (int i = 0; i < s.point_count; ++i)
    if (!in_range(s.mirror[i]) || s.mirror[s.mirror[i]] != i)
      throw std::logic_error("scheme " + s.name + ": mirror is not an involution");
  for (int i : s.outline)
    if (!in_range(i)) throw std::logic_error("scheme " + s.name + ": outline index out of range");
  for (int i : s.mouth_outline)
    if (!in_range(i)) throw std::logic_error("scheme " + s.name + ": mouth outline index out of range");
}

// Sets weight `w` on every listed point.
void weigh(LandmarkScheme& s, std::initializer_list<int> points, double w) {
  for (int i : points) s.default_weights[i] = w;
}

LandmarkScheme make_ibug68() {
  LandmarkScheme s;
  s.name = "ibug68";
  s.description = "iBUG / 300-W 68-point mark-up";
  s.point_count = 68;
  // "right" and "left" are the subject's: the right eye is on the image's left.
  s.groups = {
      {"jaw", range(0, 16), false},
      {"right_brow", range(17, 21), false},
      {"left_brow", range(22, 26), false},
      {"nose_bridge", range(27, 30), false},
      {"lower_nose", range(31, 35), false},
      {"right_eye", range(36, 41), true},
      {"left_eye", range(42, 47), true},
      {"outer_lips", range(48, 59), true},
      {"inner_lips", range(60, 67), true},
  };
  s.outline = concat({range(0, 16), reversed(range(17, 26))});
  s.mouth_outline = range(48, 59);
  s.normalising_a = 36;
  s.normalising_b = 45;
  s.normalising_name = "outer eye corners (36, 45)";
  s.lip_top = 62;
  s.lip_bottom = 66;
  s.default_weights.assign(68, 0.0);
  weigh(s, {36, 39, 42, 45, 27, 28}, 1.0);  // eye corners, upper nose
  weigh(s, {29, 30}, 0.75);
  weigh(s, {31, 32, 33, 34, 35}, 0.5);
  weigh(s, {17, 18, 19, 20, 21, 22, 23, 24, 25, 26}, 0.5);  // brow line
  weigh(s, {0, 16}, 0.5);                                   // temples
  weigh(s, {1, 15}, 0.25);
  s.mirror.resize(68);
  for (int i = 0; i <= 16; ++i) s.mirror[i] = 16 - i;
  for (int i = 17; i <= 26; ++i) s.mirror[i] = 43 - i;
  for (int i = 27; i <= 30; ++i) s.mirror[i] = i;
  for (int i = 31; i <= 35; ++i) s.mirror[i] = 66 - i;
  const int eyes[][2] = {{36, 45}, {37, 44}, {38, 43}, {39, 42}, {40, 47}, {41, 46}};
  for (auto& p : eyes) s.mirror[p[0]] = p[1], s.mirror[p[1]] = p[0];
  const int lips[][2] = {{48, 54}, {49, 53}, {50, 52}, {51, 51}, {55, 59}, {56, 58}, {57, 57},
                         {60, 64}, {61, 63}, {62, 62}, {65, 67}, {66, 66}};
  for (auto& p : lips) s.mirror[p[0]] = p[1], s.mirror[p[1]] = p[0];
  s.file_format = PointFileFormat::Pts;
  s.file_origin = 1.0;
  s.file_extension = ".pts";
  name_points(s, {{8, "jaw.chin"},
                  {27, "nose_bridge.top"},
                  {30, "nose_bridge.tip"},
                  {36, "right_eye.outer_corner"},
                  {39, "right_eye.inner_corner"},
                  {42, "left_eye.inner_corner"},
                  {45, "left_eye.outer_corner"},
                  {48, "outer_lips.right_corner"},
                  {54, "outer_lips.left_corner"},
                  {62, "inner_lips.top"},
                  {66, "inner_lips.bottom"}});
  check(s);
  return s;
}

LandmarkScheme make_fgnet68() {
  LandmarkScheme s;
  s.name = "fgnet68";
  s.description = "FGNet Talking Face 68-point mark-up";
  s.point_count = 68;
  // Image-left is the subject's right.
  s.groups = {
      {"jaw", range(0, 14), false},
      {"left_brow", range(15, 20), true},
      {"right_brow", range(21, 26), true},
      {"right_eye", range(27, 30), true},
      {"left_eye", range(32, 35), true},
      {"pupils", {31, 36}, false},
      {"nose", concat({range(37, 47), {67}}), false},
      {"outer_lips", range(48, 59), true},
      {"inner_lips", range(60, 66), false},
  };
  s.outline = concat({range(0, 14), {15, 16, 17, 23, 22, 21}});
  s.mouth_outline = range(48, 59);
  s.normalising_a = 31;
  s.normalising_b = 36;
  s.normalising_name = "pupil centres (31, 36)";
  s.lip_top = 64;
  s.lip_bottom = 61;
  s.default_weights.assign(68, 0.0);
  weigh(s, {27, 29, 32, 34, 37, 45}, 1.0);  // eye corners, top of the nose
  weigh(s, {38, 44}, 0.75);
  weigh(s, {39, 40, 41, 42, 43, 46, 47, 67}, 0.5);
  weigh(s, {15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26}, 0.5);
  weigh(s, {0, 14}, 0.5);
  weigh(s, {1, 13}, 0.25);
  s.mirror.resize(68);
  for (int i = 0; i <= 14; ++i) s.mirror[i] = 14 - i;
  for (int i = 15; i <= 20; ++i) s.mirror[i] = i + 6, s.mirror[i + 6] = i;
  for (int i = 27; i <= 31; ++i) s.mirror[i] = i + 5, s.mirror[i + 5] = i;
  const int pairs[][2] = {{37, 45}, {38, 44}, {39, 43}, {40, 42}, {41, 41}, {46, 47}, {67, 67},
                          {48, 54}, {49, 53}, {50, 52}, {51, 51}, {55, 59}, {56, 58}, {57, 57},
                          {60, 62}, {65, 63}, {61, 61}, {64, 64}, {66, 66}};
  for (auto& p : pairs) s.mirror[p[0]] = p[1], s.mirror[p[1]] = p[0];
  s.file_format = PointFileFormat::Pts;
  s.file_origin = 0.0;
  s.file_extension = ".pts";
  name_points(s, {{7, "jaw.chin"},
                  {27, "right_eye.outer_corner"},
                  {29, "right_eye.inner_corner"},
                  {31, "right_pupil"},
                  {32, "left_eye.outer_corner"},
                  {34, "left_eye.inner_corner"},
                  {36, "left_pupil"},
                  {67, "nose.tip"},
                  {48, "outer_lips.right_corner"},
                  {54, "outer_lips.left_corner"},
                  {64, "inner_lips.top"},
                  {61, "inner_lips.bottom"}});
  check(s);
  return s;
}

LandmarkScheme make_imm58() {
  LandmarkScheme s;
  s.name = "imm58";
  s.description = "IMM face database 58-point mark-up";
  s.point_count = 58;
  s.groups = {
      {"jaw", range(0, 12), false},
      {"left_eye", range(13, 20), true},
      {"right_eye", range(21, 28), true},
      {"left_brow", range(29, 33), false},
      {"right_brow", range(34, 38), false},
      {"mouth", range(39, 46), true},
      {"nose", range(47, 57), false},
  };
  s.outline = concat({range(0, 12), {33, 32, 31, 30, 29, 34, 35, 36, 37, 38}});
  s.mouth_outline = range(39, 46);  // IMM marks the outer lips only
  s.normalising_a = 21;
  s.normalising_b = 13;
  s.normalising_name = "outer eye corners (21, 13)";
  s.lip_top = 41;
  s.lip_bottom = 45;
  s.default_weights.assign(58, 0.0);
  weigh(s, {13, 17, 21, 25, 47, 57}, 1.0);
  weigh(s, {48, 56}, 0.75);
  weigh(s, {49, 50, 51, 52, 53, 54, 55}, 0.5);
  weigh(s, {29, 30, 31, 32, 33, 34, 35, 36, 37, 38}, 0.5);
  weigh(s, {0, 12}, 0.5);
  weigh(s, {1, 11}, 0.25);
  s.mirror.resize(58);
  for (int i = 0; i <= 12; ++i) s.mirror[i] = 12 - i;
  for (int i = 13; i <= 20; ++i) s.mirror[i] = i + 8, s.mirror[i + 8] = i;
  for (int i = 29; i <= 33; ++i) s.mirror[i] = i + 5, s.mirror[i + 5] = i;
  const int pairs[][2] = {{39, 43}, {40, 42}, {41, 41}, {44, 46}, {45, 45}, {47, 57},
                          {48, 56}, {49, 55}, {50, 54}, {51, 53}, {52, 52}};
  for (auto& p : pairs) s.mirror[p[0]] = p[1], s.mirror[p[1]] = p[0];
  s.file_format = PointFileFormat::Asf;
  s.file_origin = 0.0;
  s.file_extension = ".asf";
  name_points(s, {{6, "jaw.chin"},
                  {13, "left_eye.outer_corner"},
                  {17, "left_eye.inner_corner"},
                  {21, "right_eye.outer_corner"},
                  {25, "right_eye.inner_corner"},
                  {39, "mouth.right_corner"},
                  {43, "mouth.left_corner"}});
  check(s);
  return s;
}

const std::vector<LandmarkScheme>& registry() {
  static const std::vector<LandmarkScheme> schemes = {make_ibug68(), make_fgnet68(), make_imm58()};
  return schemes;
}

}  // namespace

const LandmarkGroup* LandmarkScheme::group(const std::string& group_name) const {
  for (const auto& g : groups)
    if (g.name == group_name) return &g;
  return nullptr;
}

const std::vector<int>& LandmarkScheme::group_points(const std::string& group_name) const {
  if (const LandmarkGroup* g = group(group_name)) return g->points;
  throw std::invalid_argument("scheme " + name + " has no group '" + group_name + "'");
}

const LandmarkScheme& scheme_by_name(const std::string& name) {
  for (const auto& s : registry())
    if (s.name == name) return s;
  std::string known;
  for (const auto& n : scheme_names()) known += (known.empty() ? "" : ", ") + n;
  throw std::invalid_argument("unknown landmark scheme '" + name + "' (known: " + known + ")");
}

const std::vector<std::string>& scheme_names() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> n;
    for (const auto& s : registry()) n.push_back(s.name);
    return n;
  }();
  return names;
}

Eigen::VectorXd checked_weights(const LandmarkScheme& scheme, const std::vector<double>& weights) {
  if (static_cast<int>(weights.size()) != scheme.point_count)
    throw std::invalid_argument("landmark weights: " + std::to_string(weights.size()) + " values given, scheme " +
                                scheme.name + " has " + std::to_string(scheme.point_count) + " landmarks");
  int positive = 0;
  double largest = 0;
  for (size_t i = 0; i < weights.size(); ++i) {
    if (!std::isfinite(weights[i])) throw std::invalid_argument("landmark weights: value " + std::to_string(i) + " is not a number");
    if (weights[i] < 0)
      throw std::invalid_argument("landmark weights: value " + std::to_string(i) + " (" + scheme.point_names[i] +
                                  ") is negative");
    positive += weights[i] > 0;
    largest = std::max(largest, weights[i]);
  }
  if (positive == 0) throw std::invalid_argument("landmark weights: all are zero");
  if (positive < 2) throw std::invalid_argument("landmark weights: at least two landmarks need a weight above zero");
  // Scaled by the largest weight first, so that the sum is at most the
  // number of landmarks: weights near the largest double would overflow it.
  Eigen::VectorXd w(weights.size());
  for (size_t i = 0; i < weights.size(); ++i) w[static_cast<Eigen::Index>(i)] = weights[i] / largest;
  // Weights below about 1e-308 of the largest become 0 (or subnormal) here.
  if ((w.array() > 0).count() < 2)
    throw std::invalid_argument("landmark weights: at least two landmarks need a weight above zero (the others are "
                                "too small beside the largest to count)");
  return w / w.sum();
}

}  // namespace aam
