#include "aam/detector.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <stdexcept>

#include "aam/cnn_detector.h"
#include "aam/version.h"
#include "aam/working_image.h"
#if AAM_HAVE_DLIB
#include "aam/hog_detector.h"
#endif

namespace fs = std::filesystem;

namespace aam {
namespace {

bool ends_with(const std::string& s, const std::string& tail) {
  return s.size() >= tail.size() && s.compare(s.size() - tail.size(), tail.size(), tail) == 0;
}

bool is_cascade(const std::string& name) { return ends_with(name, ".xml"); }
bool is_network(const std::string& name) { return ends_with(name, ".onnx"); }

std::string env(const char* name) {
  const char* v = std::getenv(name);
  return v && *v ? v : "";
}

}  // namespace

std::vector<Detection> FaceDetector::detect_scored(const cv::Mat& frame, const PixelLayout& layout) {
  std::vector<Detection> out;
  for (const auto& b : detect(frame, layout)) out.push_back({b, 1.0});
  return out;
}

std::vector<cv::Rect> ScoringFaceDetector::detect(const cv::Mat& frame, const PixelLayout& layout) {
  std::vector<cv::Rect> boxes;
  for (const auto& d : detect_scored(frame, layout)) boxes.push_back(d.box);
  return boxes;
}

std::vector<cv::Rect> FaceDetector::detect_near(const cv::Mat& frame, const PixelLayout& layout, const cv::Rect& region,
                                                double face_width) {
  std::vector<cv::Rect> near;
  for (const auto& b : detect(frame, layout)) {
    const cv::Point c(b.x + b.width / 2, b.y + b.height / 2);
    if (region.contains(c) && b.width > 0.4 * face_width && b.width < 2.5 * face_width) near.push_back(b);
  }
  return near;
}

const std::vector<std::string>& detector_preference() {
  // By the measurements in docs/results.md: the CNN finds the most faces,
  // turned ones too, within the time budget; the Haar cascade is the
  // fallback that needs no download; the LBP cascade finds fewer faces; dlib's
  // HOG detector finds many but takes several times the budget.
  static const std::vector<std::string> order{kCnnDetector, kHaarCascade, kLbpCascade, kHogDetector};
  return order;
}

bool detector_supported(const std::string& name) {
  if (name == kHogDetector) return AAM_HAVE_DLIB != 0;
  return is_cascade(name) || is_network(name);
}

DetectorCalibration default_detector_settings(const std::string& name) {
  DetectorCalibration s;
  s.detector = name;
  if (is_cascade(name)) {
    // The LBP cascade's 45-pixel window needs a larger frame than Haar's 20.
    if (fs::path(name).filename() == kLbpCascade) s.detection_width = 320;
  } else if (is_network(name)) {
    s.score_threshold = 0.65;  // the values the network's own package uses
    s.overlap_threshold = 0.4;
  } else if (name == kHogDetector) {
    s.detection_width = 360;
    s.score_threshold = 0;
  } else {
    throw std::invalid_argument("unknown face detector '" + name + "' (known: " + kHaarCascade + ", " + kLbpCascade +
                                " or another OpenCV cascade *.xml, " + kCnnDetector + ", " + kHogDetector + ")");
  }
  return s;
}

std::unique_ptr<FaceDetector> make_detector(const DetectorCalibration& settings, const std::string& cascade_dir) {
  const std::string& name = settings.detector;
  if (is_cascade(name))
    return std::make_unique<CascadeDetector>(settings, cascade_dir.empty() ? default_cascade_dir() : cascade_dir);
  if (is_network(name)) return std::make_unique<CnnFaceDetector>(settings, find_detector_file(name));
  if (name == kHogDetector) {
#if AAM_HAVE_DLIB
    return std::make_unique<HogFaceDetector>(settings);
#else
    throw DetectorUnavailable(std::string(kHogDetector) +
                              ": this build has no dlib (install Debian's libdlib-dev and reconfigure)");
#endif
  }
  default_detector_settings(name);  // throws, naming the known detectors
  throw std::invalid_argument("unknown face detector '" + name + "'");
}

std::unique_ptr<FaceDetector> make_detector(const std::string& name) {
  return make_detector(default_detector_settings(name));
}

ChosenDetector make_detector_for(const FittingData& fitting, const std::string& wanted) {
  std::vector<const DetectorCalibration*> candidates;
  if (!wanted.empty()) {
    const DetectorCalibration* c = fitting.calibration_for(wanted);
    if (!c) {
      std::string known;
      for (const auto& d : fitting.calibrations) known += (known.empty() ? "" : ", ") + d.detector;
      throw DetectorUnavailable("the model has no calibration for the face detector " + wanted + " (it has: " + known +
                                "; train it with aamtool train --detector " + wanted + ")");
    }
    candidates.push_back(c);
  } else {
    for (const auto& name : detector_preference())
      if (const DetectorCalibration* c = fitting.calibration_for(name)) candidates.push_back(c);
    for (const auto& c : fitting.calibrations)
      if (std::find(candidates.begin(), candidates.end(), &c) == candidates.end()) candidates.push_back(&c);
  }
  if (candidates.empty()) throw DetectorUnavailable("the model has no face detector calibration");
  std::string why;
  for (const DetectorCalibration* c : candidates) {
    try {
      return {make_detector(*c), *c};
    } catch (const DetectorUnavailable& e) {
      why += std::string(why.empty() ? "" : "; ") + e.what();
    }
  }
  throw DetectorUnavailable("no face detector of the model can be used here: " + why);
}

std::string default_cascade_dir() {
  const std::string dir = env("AAM_CASCADE_DIR");
  return dir.empty() ? AAM_CASCADE_DIR : dir;
}

std::string find_cascade(const std::string& cascade_dir, const std::string& name) {
  if (fs::path(name).is_absolute()) return name;
  for (const char* sub : {"haarcascades", "lbpcascades", ""}) {
    const fs::path p = fs::path(cascade_dir) / sub / name;
    std::error_code ec;
    if (fs::is_regular_file(p, ec)) return p.string();
  }
  return (fs::path(cascade_dir) / name).string();
}

std::vector<std::string> detector_search_path() {
  std::vector<std::string> dirs;
  if (const std::string d = env("AAM_DETECTOR_DIR"); !d.empty()) dirs.push_back(d);
  if (const std::string cache = env("XDG_CACHE_HOME"); !cache.empty())
    dirs.push_back((fs::path(cache) / "aamfaceswap").string());
  else if (const std::string home = env("HOME"); !home.empty())
    dirs.push_back((fs::path(home) / ".cache" / "aamfaceswap").string());
  dirs.push_back(AAM_DETECTOR_INSTALL_DIR);
  return dirs;
}

std::string find_detector_file(const std::string& name) {
  std::error_code ec;
  if (fs::path(name).has_parent_path()) {
    if (fs::is_regular_file(name, ec)) return name;
    throw DetectorUnavailable("no face detector network " + name);
  }
  std::string looked;
  for (const auto& dir : detector_search_path()) {
    const fs::path p = fs::path(dir) / name;
    if (fs::is_regular_file(p, ec)) return p.string();
    looked += (looked.empty() ? "" : ", ") + dir;
  }
  throw DetectorUnavailable("no face detector network " + name + " in " + looked +
                            " (fetch it with: bash scripts/fetch-asset.sh " + name +
                            ", or set AAM_DETECTOR_DIR to its folder)");
}

CascadeDetector::CascadeDetector(const DetectorCalibration& settings, const std::string& cascade_dir)
    : settings_(settings) {
  const std::string path = find_cascade(cascade_dir, settings.detector);
  bool ok = false;
  try {
    ok = classifier_.load(path);
  } catch (const cv::Exception&) {
    ok = false;
  }
  if (!ok || classifier_.empty())
    throw DetectorUnavailable("cannot load the face detector cascade " + path +
                              " (install Debian's opencv-data, or set AAM_CASCADE_DIR)");
}

std::vector<Detection> CascadeDetector::detect_scored(const cv::Mat& frame, const PixelLayout& layout) {
  const int factor = std::max(1, static_cast<int>(std::ceil(frame.cols / settings_.detection_width)));
  shrink_to_grey(frame, layout, cv::Rect(0, 0, frame.cols, frame.rows), factor, small_);
  std::vector<Detection> out;
  if (small_.empty()) return out;
  const int min_side = std::max(12, static_cast<int>(settings_.min_face_fraction * small_.cols));
  std::vector<cv::Rect> found;
  std::vector<int> neighbours;
  classifier_.detectMultiScale(small_, found, neighbours, settings_.scale_factor, settings_.min_neighbours, 0,
                               cv::Size(min_side, min_side));
  for (size_t k = 0; k < found.size(); ++k) {
    const cv::Rect& r = found[k];
    out.push_back({cv::Rect(r.x * factor, r.y * factor, r.width * factor, r.height * factor),
                   k < neighbours.size() ? static_cast<double>(neighbours[k]) : 1.0});
  }
  sort_largest_first(out);
  return out;
}

std::vector<cv::Rect> CascadeDetector::detect_near(const cv::Mat& frame, const PixelLayout& layout,
                                                   const cv::Rect& region, double face_width) {
  const cv::Rect roi = region & cv::Rect(0, 0, frame.cols, frame.rows);
  // The cascade's own window is 20-24 pixels: shrink the face to about 40.
  const int factor = std::max(1, static_cast<int>(face_width / 40.0));
  shrink_to_grey(frame, layout, roi, factor, small_);
  std::vector<cv::Rect> found;
  if (small_.cols < 24 || small_.rows < 24) return found;
  const double w = face_width / factor;
  const int lo = std::max(16, static_cast<int>(0.5 * w)), hi = std::max(lo + 1, static_cast<int>(2.0 * w));
  classifier_.detectMultiScale(small_, found, settings_.scale_factor, settings_.min_neighbours, 0, cv::Size(lo, lo),
                               cv::Size(hi, hi));
  for (auto& r : found) r = cv::Rect(roi.x + r.x * factor, roi.y + r.y * factor, r.width * factor, r.height * factor);
  return found;
}

void sort_largest_first(std::vector<Detection>& detections) {
  std::stable_sort(detections.begin(), detections.end(), [](const Detection& a, const Detection& b) {
    return a.box.area() != b.box.area() ? a.box.area() > b.box.area() : a.score > b.score;
  });
}

std::vector<Detection> suppress_overlaps(const std::vector<Detection>& detections, double overlap) {
  std::vector<Detection> by_score = detections, kept;
  std::stable_sort(by_score.begin(), by_score.end(),
                   [](const Detection& a, const Detection& b) { return a.score > b.score; });
  for (const auto& d : by_score) {
    bool suppressed = false;
    for (const auto& k : kept) {
      const double inter = (d.box & k.box).area();
      const double uni = d.box.area() + k.box.area() - inter;
      if (uni > 0 && inter / uni > overlap) {
        suppressed = true;
        break;
      }
    }
    if (!suppressed) kept.push_back(d);
  }
  return kept;
}

const cv::Rect* box_of_face(const std::vector<cv::Rect>& boxes, const Shape& shape) {
  const double x0 = shape.col(0).minCoeff(), x1 = shape.col(0).maxCoeff();
  const double y0 = shape.col(1).minCoeff(), y1 = shape.col(1).maxCoeff();
  const Eigen::Vector2d centre(0.5 * (x0 + x1), 0.5 * (y0 + y1));
  const double size = std::max(x1 - x0, y1 - y0);
  const cv::Rect* best = nullptr;
  double best_d = 1e300;
  for (const auto& b : boxes) {
    const Eigen::Vector2d c(b.x + 0.5 * b.width, b.y + 0.5 * b.height);
    const double d = (c - centre).norm();
    if (d > 0.35 * size || b.width < 0.4 * size || b.width > 2.0 * size) continue;
    if (d < best_d) best_d = d, best = &b;
  }
  return best;
}

}  // namespace aam
