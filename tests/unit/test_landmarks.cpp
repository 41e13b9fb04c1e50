// Landmark files (.pts, .asf) and landmark schemes.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <random>
#include <set>

#include "aam/landmark_io.h"
#include "aam/scheme.h"
#include "test_support.h"

using namespace aam;
using testing_support::TempDir;

namespace {

Shape random_shape(int n, unsigned seed) {
  std::mt19937 gen(seed);
  std::uniform_real_distribution<double> u(0, 700);
  Shape s(n, 2);
  for (int i = 0; i < n; ++i) s(i, 0) = u(gen), s(i, 1) = u(gen);
  return s;
}

void write_text(const std::string& path, const std::string& text) { std::ofstream(path) << text; }

}  // namespace

TEST(Pts, RoundTripIsExactForZeroBasedFiles) {
  TempDir tmp;
  const Shape s = random_shape(68, 1);
  write_pts(tmp.file("a.pts"), s, 0.0);
  const Shape r = read_pts(tmp.file("a.pts"), 0.0);
  ASSERT_EQ(r.rows(), 68);
  EXPECT_EQ(r, s);
}

TEST(Pts, RoundTripThroughOneBasedFilesKeepsCoordinates) {
  TempDir tmp;
  const Shape s = random_shape(68, 2);
  write_pts(tmp.file("a.pts"), s, 1.0);
  const Shape r = read_pts(tmp.file("a.pts"), 1.0);
  EXPECT_LT((r - s).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(Pts, OneBasedFilesAreShiftedToZeroBased) {
  TempDir tmp;
  write_text(tmp.file("a.pts"), "version: 1\nn_points: 2\n{\n1 1\n10.5 20.25\n}\n");
  const Shape r = read_pts(tmp.file("a.pts"), 1.0);
  EXPECT_DOUBLE_EQ(r(0, 0), 0.0);
  EXPECT_DOUBLE_EQ(r(0, 1), 0.0);
  EXPECT_DOUBLE_EQ(r(1, 0), 9.5);
  EXPECT_DOUBLE_EQ(r(1, 1), 19.25);
  // Written back for the scheme, the file says what it said before.
  write_pts(tmp.file("b.pts"), r, 1.0);
  std::ifstream in(tmp.file("b.pts"));
  std::string all((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_EQ(all, "version: 1\nn_points: 2\n{\n1 1\n10.5 20.25\n}\n");
}

TEST(Pts, ToleratesWindowsLineEndsAndBlankLines) {
  TempDir tmp;
  write_text(tmp.file("a.pts"), "version: 1\r\nn_points:  2\r\n\r\n{\r\n3 4\r\n5 6\r\n}\r\n");
  const Shape r = read_pts(tmp.file("a.pts"), 0.0);
  EXPECT_EQ(r(1, 1), 6.0);
}

TEST(Pts, RejectsMalformedFilesWithTheFileName) {
  TempDir tmp;
  const std::vector<std::pair<std::string, std::string>> bad = {
      {"", "not a .pts file"},
      {"hello\n", "not a .pts file"},
      {"version: 1\n{\n1 2\n}\n", "n_points"},
      {"version: 1\nn_points: x\n{\n}\n", "invalid point count"},
      {"version: 1\nn_points: 2\n1 2\n3 4\n", "missing '{'"},
      {"version: 1\nn_points: 3\n{\n1 2\n3 4\n}\n", "expected 3 points, found 2"},
      {"version: 1\nn_points: 2\n{\n1 2\n3 4\n5 6\n}\n", "expected '}'"},
      {"version: 1\nn_points: 2\n{\n1 2\n3 nan\n}\n", "cannot parse"},
      {"version: 1\nn_points: 2\n{\n1 2\n3 4 5\n}\n", "cannot parse"},
      {"version: 1\nn_points: 2\n{\n1 2\n", "expected 2 points"},
  };
  for (size_t k = 0; k < bad.size(); ++k) {
    const std::string path = tmp.file("bad" + std::to_string(k) + ".pts");
    write_text(path, bad[k].first);
    try {
      read_pts(path, 0);
      ADD_FAILURE() << "accepted: " << bad[k].first;
    } catch (const LandmarkFileError& e) {
      EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(bad[k].second), std::string::npos) << e.what();
    }
  }
  EXPECT_THROW(read_pts(tmp.file("missing.pts"), 0), LandmarkFileError);
}

TEST(Asf, ReadsRelativeCoordinatesAndExtraColumns) {
  TempDir tmp;
  write_text(tmp.file("a.asf"),
             "# comment\n\n3\n\n# points\n"
             "0 \t4 \t0.5 \t0.25 \t0 \t0 \t1\n"
             "0 \t4 \t0.1 \t0.2 \t1 \t0 \t2\t0.00\t0.00\t0.00\n"
             "0 \t4 \t1.0 \t1.0 \t2 \t1 \t2\n\n#\n# host image\n#\nface.jpg\n");
  const Shape r = read_asf(tmp.file("a.asf"), 640, 480);
  ASSERT_EQ(r.rows(), 3);
  EXPECT_DOUBLE_EQ(r(0, 0), 320);
  EXPECT_DOUBLE_EQ(r(0, 1), 120);
  EXPECT_DOUBLE_EQ(r(1, 0), 64);
  EXPECT_DOUBLE_EQ(r(2, 1), 480);
}

TEST(Asf, WriteThenReadReturnsTheShape) {
  TempDir tmp;
  const LandmarkScheme& imm = scheme_by_name("imm58");
  Shape s = random_shape(58, 3) * (480.0 / 700.0);
  write_landmarks(tmp.file("a.asf"), s, imm, 640, 480);
  const Shape r = read_landmarks(tmp.file("a.asf"), imm, 640, 480);
  EXPECT_LT((r - s).cwiseAbs().maxCoeff(), 1e-9);
}

TEST(Asf, RejectsMissingSizeAndWrongCounts) {
  TempDir tmp;
  write_text(tmp.file("a.asf"), "2\n0 4 0.5 0.5 0 0 1\n");
  EXPECT_THROW(read_asf(tmp.file("a.asf"), 0, 0), LandmarkFileError);
  EXPECT_THROW(read_asf(tmp.file("a.asf"), 640, 480), LandmarkFileError);
  write_text(tmp.file("b.asf"), "2\n0 4 0.5 0.5 1 0 1\n0 4 0.5 0.5 0 0 1\n");
  EXPECT_THROW(read_asf(tmp.file("b.asf"), 640, 480), LandmarkFileError);
}

// Each of these reached undefined behaviour or an unbounded allocation once
// (docs/reliability.md): the point count is checked as a number before it is
// converted or used to size anything.
TEST(Asf, HostileCountsAndCoordinatesAreRefusedWithTheFileName) {
  const std::vector<std::pair<std::string, std::string>> bad = {
      {"1e300\n0 4 0.5 0.5 0 0 1\n", "invalid point count '1e300'"},
      {"-2147483649\n", "invalid point count"},
      {"2.5\n", "invalid point count '2.5'"},
      {"100001\n", "invalid point count '100001'"},
      {"0\n", "invalid point count '0'"},
      {"1\n0 4 0.5 0.5 0 0 1\n0 4 0.5 0.5 1 0 1\n", "more than the 1 points it declares"},
      {"2\n0 4 1e308 0.5 0 0 1\n0 4 0.5 0.5 1 0 1\n", "point out of range"},
  };
  for (const auto& [text, words] : bad) {
    try {
      parse_asf(text, "hostile.asf", 640, 480);
      ADD_FAILURE() << "accepted: " << text;
    } catch (const LandmarkFileError& e) {
      EXPECT_EQ(std::string(e.what()).rfind("hostile.asf: ", 0), 0u) << e.what();
      EXPECT_NE(std::string(e.what()).find(words), std::string::npos) << e.what();
    }
  }
  const Shape ok = parse_asf("2\n0 4 0.5 0.5 0 0 1\n0 4 0.25 1 1 0 1\nhost.jpg\n", "ok.asf", 640, 480);
  EXPECT_EQ(ok(1, 0), 160);
}

TEST(Pts, HostileCountsAreRefusedBeforeAnythingIsAllocated) {
  const std::vector<std::pair<std::string, std::string>> bad = {
      {"version: 1\nn_points: 1e300\n{\n}\n", "invalid point count '1e300'"},
      {"version: 1\nn_points: 100001\n{\n}\n", "invalid point count"},
      {"version: 1\nn_points: 99999\n{\n1 2\n}\n", "declares 99999 points in a file of 5 lines"},
      {"version: 1\nn_points: -1\n{\n}\n", "invalid point count '-1'"},
  };
  for (const auto& [text, words] : bad) {
    try {
      parse_pts(text, "hostile.pts", 0);
      ADD_FAILURE() << "accepted: " << text;
    } catch (const LandmarkFileError& e) {
      EXPECT_EQ(std::string(e.what()).rfind("hostile.pts: ", 0), 0u) << e.what();
      EXPECT_NE(std::string(e.what()).find(words), std::string::npos) << e.what();
    }
  }
}

TEST(Landmarks, FilesTooLargeToBeLandmarksAreRefusedUnread) {
  TempDir tmp;
  // Sparse: nothing is written, and nothing must be read.
  for (const char* name : {"big.pts", "big.asf"}) {
    std::ofstream(tmp.file(name)) << "version: 1\n";
    std::filesystem::resize_file(tmp.file(name), std::uintmax_t(2) << 30);
  }
  try {
    read_pts(tmp.file("big.pts"), 0);
    ADD_FAILURE() << "accepted a 2 GiB .pts file";
  } catch (const LandmarkFileError& e) {
    EXPECT_NE(std::string(e.what()).find("too large for a landmark file"), std::string::npos) << e.what();
  }
  EXPECT_THROW(read_asf(tmp.file("big.asf"), 640, 480), LandmarkFileError);
  try {
    read_pts(tmp.path().string(), 0);
    ADD_FAILURE() << "accepted a folder";
  } catch (const LandmarkFileError& e) {
    EXPECT_NE(std::string(e.what()).find("is a folder"), std::string::npos) << e.what();
  }
}

TEST(Landmarks, SchemeConventionDecidesTheOrigin) {
  TempDir tmp;
  write_text(tmp.file("a.pts"), "version: 1\nn_points: 68\n{\n" + [] {
    std::string s;
    for (int i = 0; i < 68; ++i) s += std::to_string(i + 1) + " 5\n";
    return s;
  }() + "}\n");
  const Shape ibug = read_landmarks(tmp.file("a.pts"), scheme_by_name("ibug68"));
  const Shape fgnet = read_landmarks(tmp.file("a.pts"), scheme_by_name("fgnet68"));
  EXPECT_DOUBLE_EQ(ibug(0, 0), 0.0);
  EXPECT_DOUBLE_EQ(fgnet(0, 0), 1.0);
  EXPECT_THROW(read_landmarks(tmp.file("a.pts"), scheme_by_name("imm58")), LandmarkFileError);
}

TEST(Schemes, AllAreRegisteredAndUnknownNamesAreRefused) {
  EXPECT_EQ(scheme_names(), (std::vector<std::string>{"ibug68", "fgnet68", "imm58"}));
  try {
    scheme_by_name("dlib5");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("ibug68"), std::string::npos);
  }
}

TEST(Schemes, TablesAreConsistent) {
  for (const auto& name : scheme_names()) {
    const LandmarkScheme& s = scheme_by_name(name);
    SCOPED_TRACE(name);
    EXPECT_EQ(static_cast<int>(s.point_names.size()), s.point_count);
    std::set<std::string> unique_names(s.point_names.begin(), s.point_names.end());
    EXPECT_EQ(static_cast<int>(unique_names.size()), s.point_count);
    // Every point belongs to exactly one group.
    std::vector<int> seen(s.point_count, 0);
    for (const auto& g : s.groups)
      for (int i : g.points) ++seen[i];
    for (int i = 0; i < s.point_count; ++i) EXPECT_EQ(seen[i], 1) << "point " << i;
    // The outline is a simple polygon of distinct points, at least the jaw.
    std::set<int> outline(s.outline.begin(), s.outline.end());
    EXPECT_EQ(outline.size(), s.outline.size());
    for (int i : s.group_points("jaw")) EXPECT_TRUE(outline.count(i));
    // Mirror maps the normalising pair onto itself, swapped.
    EXPECT_EQ(s.mirror[s.normalising_a], s.normalising_b);
    // The mouth outline: distinct points, a left-right symmetric contour, and
    // where the scheme marks no inner lips, the opening is measured on it.
    const std::set<int> mouth(s.mouth_outline.begin(), s.mouth_outline.end());
    EXPECT_GE(mouth.size(), 8u);
    EXPECT_EQ(mouth.size(), s.mouth_outline.size());
    for (int i : mouth) EXPECT_TRUE(mouth.count(s.mirror[i])) << "mouth point " << i;
    if (!s.group("inner_lips")) {
      EXPECT_TRUE(mouth.count(s.lip_top));
      EXPECT_TRUE(mouth.count(s.lip_bottom));
    }
    // Weights: non-negative, eye corners high, lips and jaw bottom zero.
    for (double w : s.default_weights) EXPECT_GE(w, 0.0);
    const auto& jaw = s.group_points("jaw");
    EXPECT_EQ(s.default_weights[jaw[jaw.size() / 2]], 0.0) << "chin must not steer the alignment";
    EXPECT_EQ(s.default_weights[s.lip_top], 0.0);
    EXPECT_EQ(s.default_weights[s.lip_bottom], 0.0);
  }
}

TEST(Schemes, Ibug68MatchesTheStandardLayout) {
  const LandmarkScheme& s = scheme_by_name("ibug68");
  EXPECT_EQ(s.normalising_a, 36);
  EXPECT_EQ(s.normalising_b, 45);
  EXPECT_EQ(s.group_points("inner_lips").front(), 60);
  EXPECT_EQ(s.point_names[36], "right_eye.outer_corner");
  for (int i : {36, 39, 42, 45}) EXPECT_EQ(s.default_weights[i], 1.0);
  for (int i : {37, 38, 40, 41, 43, 44, 46, 47}) EXPECT_EQ(s.default_weights[i], 0.0) << "eyelid " << i;
  for (int i = 48; i < 68; ++i) EXPECT_EQ(s.default_weights[i], 0.0) << "lip " << i;
  EXPECT_EQ(s.mirror[0], 16);
  EXPECT_EQ(s.mirror[39], 42);
  EXPECT_EQ(s.file_origin, 1.0);
}

TEST(Schemes, Fgnet68NormalisesByPupils) {
  const LandmarkScheme& s = scheme_by_name("fgnet68");
  EXPECT_EQ(s.normalising_a, 31);
  EXPECT_EQ(s.normalising_b, 36);
  EXPECT_EQ(s.group_points("jaw").size(), 15u);
  EXPECT_EQ(s.file_origin, 0.0);
  EXPECT_EQ(s.default_weights[31], 0.0) << "pupils move with gaze, not the skull";
}
