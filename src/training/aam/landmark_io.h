// Landmark files: iBUG .pts and IMM .asf.
//
// Internally every coordinate is 0-based: the centre of the top-left pixel is
// (0, 0), as in OpenCV. Files are converted on read and back on write with the
// scheme's convention (LandmarkScheme::file_origin / file_format), so a file
// written for a scheme compares directly with that dataset's ground truth.
#pragma once

#include <stdexcept>
#include <string>

#include "aam/shape.h"

namespace aam {

struct LandmarkScheme;

class LandmarkFileError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Both readers refuse a file above 1 MiB before reading it, and a point count
// above 100,000 or beyond the lines the file holds.
//
// iBUG .pts: "version: 1", "n_points: N", "{", N lines "x y", "}".
// `origin` is the file's coordinate of the top-left pixel centre (1 for 300-W).
Shape read_pts(const std::string& path, double origin);
// The same from the file's text; `path` only names it in errors.
Shape parse_pts(const std::string& text, const std::string& path, double origin);
void write_pts(const std::string& path, const Shape& shape, double origin);

// IMM .asf: coordinates relative to the image size (x * width, y * height).
Shape read_asf(const std::string& path, int image_width, int image_height);
Shape parse_asf(const std::string& text, const std::string& path, int image_width, int image_height);
// Writes the points with the scheme's groups as paths (closed groups connect
// back to their first point), as the IMM files do.
void write_asf(const std::string& path, const Shape& shape, const LandmarkScheme& scheme,
               int image_width, int image_height, const std::string& host_image = "");

// Reads or writes a landmark file in `scheme`'s convention. The image size is
// only used by .asf files.
Shape read_landmarks(const std::string& path, const LandmarkScheme& scheme, int image_width = 0,
                     int image_height = 0);
void write_landmarks(const std::string& path, const Shape& shape, const LandmarkScheme& scheme,
                     int image_width = 0, int image_height = 0);

}  // namespace aam
