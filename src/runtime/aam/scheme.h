// Landmark schemes: the names, groups and triangulation-independent facts of a
// landmark mark-up (iBUG 68, FGNet Talking Face 68, IMM 58).
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

namespace aam {

// How a dataset of this scheme stores its landmarks on disk.
enum class PointFileFormat {
  Pts,  // iBUG .pts text files, absolute pixel coordinates
  Asf,  // IMM .asf files, coordinates relative to the image size
};

struct LandmarkGroup {
  std::string name;
  std::vector<int> points;
  bool closed = false;  // a closed contour (eyes, lips) rather than an open curve
};

struct LandmarkScheme {
  std::string name;
  std::string description;
  int point_count = 0;
  std::vector<std::string> point_names;
  std::vector<LandmarkGroup> groups;

  // The face outline, in polygon order: the boundary of the region that is
  // replaced when a face is composited.
  std::vector<int> outline;

  // The two points whose distance normalises landmark errors, and what they are.
  int normalising_a = 0;
  int normalising_b = 0;
  std::string normalising_name;

  // The outer lip contour, in polygon order: the mouth that compositing
  // keeps the colour map on (map_colours_keeping_dark_hues).
  std::vector<int> mouth_outline;

  // The inner-lip pair whose distance measures mouth opening.
  int lip_top = 0;
  int lip_bottom = 0;

  // Default weights for the rigid alignment of a synthesised face onto a head:
  // high on points that move with the skull, zero on lips, jaw and eyelids.
  std::vector<double> default_weights;

  // Index of each point's left-right mirror image, for flipped training data.
  std::vector<int> mirror;

  // Landmark file convention of this scheme's datasets. `file_origin` is the
  // coordinate the files give to the centre of the top-left pixel: 1 for the
  // 300-W / Matlab convention, 0 for FGNet. Internally every coordinate is
  // 0-based (OpenCV's convention).
  PointFileFormat file_format = PointFileFormat::Pts;
  double file_origin = 0.0;
  std::string file_extension;  // ".pts" or ".asf"

  const LandmarkGroup* group(const std::string& group_name) const;
  // Points of the named group; throws std::invalid_argument for an unknown name.
  const std::vector<int>& group_points(const std::string& group_name) const;
};

// The scheme registered under `name` ("ibug68", "fgnet68", "imm58"); throws
// std::invalid_argument naming the known schemes otherwise.
const LandmarkScheme& scheme_by_name(const std::string& name);
const std::vector<std::string>& scheme_names();

// A scheme's landmark weights for placement (docs/method.md, section 3),
// checked and normalised to sum 1: one per point, ≥ 0, at least two above
// zero. Throws std::invalid_argument naming the problem otherwise.
Eigen::VectorXd checked_weights(const LandmarkScheme& scheme, const std::vector<double>& weights);

}  // namespace aam
