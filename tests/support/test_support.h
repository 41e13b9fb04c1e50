// Helpers shared by the unit and data tests: temporary folders, the shared
// data folder, and synthetic faces that need no data at all.
#pragma once

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <memory>
#include <random>
#include <string>

#include "aam/model.h"
#include "aam/model_builder.h"
#include "aam/scheme.h"
#include "aam/shape.h"
#include "aam/similarity.h"

namespace testing_support {

namespace fs = std::filesystem;

// A fresh folder under the system temp dir, removed when the object goes.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const fs::path& path() const { return path_; }
  std::string file(const std::string& name) const { return (path_ / name).string(); }

 private:
  fs::path path_;
};

// The shared face data folder (AAM_SHARED_DATA, set by meson), or "" when it
// is absent.
std::string shared_data_dir();

// For a test binary that needs the shared data: returns the folder, or prints
// why the tests skip and exits with meson's skip status (77).
std::string require_shared_data(const std::vector<std::string>& subfolders);

// The CNN face detector's network file (aam::find_detector_file of
// fr_detect.onnx), or "" when it is not here, with the reason in `why`.
std::string detector_network_path(std::string* why = nullptr);
// For a test binary that needs it: the path, or prints why the tests skip
// (and how to fetch it) and exits with meson's skip status (77).
std::string require_detector_network();
// Peak resident memory of this process in kB (VmHWM) since the last
// reset_peak_memory(), which asks Linux to restart the peak from the present
// (/proc/self/clear_refs); for checking that a refused input allocated little.
long peak_memory_kb();
void reset_peak_memory();

// A shipped model's path: in AAMFACESWAP_MODEL_DIR (set by meson to the
// source tree's models/), or ./models.
std::string shipped_model_path(const std::string& file);
// That model, loaded once per test program.
std::shared_ptr<const aam::Model> shipped_model(const std::string& file);

// The similarity x ↦ scale · R(angle) x + (tx, ty).
aam::Similarity2 similarity(double scale, double angle, double tx, double ty);

// A plausible 68-point iBUG face layout, about 100 px wide, centred at the
// origin: jaw, brows, nose, eyes and lips as arcs and ellipses.
aam::Shape synthetic_ibug68_shape();

// A smooth, face-sized colour image with structure at several scales, so that
// warps and fits have something to lock on to.
cv::Mat synthetic_texture_image(int width, int height, unsigned seed);

// Writes `count` synthetic annotated images (PNG + 1-based .pts, the ibug68
// convention) into `dir`: the base shape with random similarity and smooth
// non-rigid deformation, over textures mixed from a few random components.
std::vector<aam::TrainingImage> write_synthetic_dataset(const fs::path& dir, int count, unsigned seed,
                                                         int image_size = 200);

// A small appearance model (no fitting data) of `images` (such as
// write_synthetic_dataset's), quick to build: a texture frame 30 pixels wide,
// `modes` shape and `modes` texture modes.
aam::Model small_model_of(const std::vector<aam::TrainingImage>& images, int modes);

}  // namespace testing_support
