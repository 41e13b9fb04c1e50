// Face detection to start tracking and to recover after a loss. The
// candidates, measured by tests/bench/bench_detection.cpp (docs/results.md,
// "Detection"): OpenCV's cascades (Debian package opencv-data) on a shrunk
// grey frame, a small CNN (fr_detect.onnx, run by OpenCV's dnn module; see
// cnn_detector.h) and, in builds with dlib, dlib's HOG detector.
#pragma once

#include <memory>
#include <opencv2/core.hpp>
#include <opencv2/objdetect.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "aam/fitting_data.h"
#include "aam/pixel_layout.h"
#include "aam/shape.h"

namespace aam {

// A face box and the detector's confidence in it: the CNN's face
// probability, the HOG detector's SVM score, or a cascade's count of merged
// neighbouring windows.
struct Detection {
  cv::Rect box;
  double score = 0;
};

// One detector instance is used by one thread at a time: it keeps buffers
// (and the CNN its network) between calls. Make one per thread.
class FaceDetector {
 public:
  virtual ~FaceDetector() = default;
  // Boxes of the faces in `frame`, in frame coordinates, largest first. A
  // box may reach past the frame's edge (a face cut by it).
  virtual std::vector<cv::Rect> detect(const cv::Mat& frame, const PixelLayout& layout) = 0;
  // The same with each box's score, largest first. By default, detect()'s
  // boxes with score 1.
  virtual std::vector<Detection> detect_scored(const cv::Mat& frame, const PixelLayout& layout);
  // Boxes of faces about `face_width` wide within `region` (to confirm a
  // tracked face cheaply). By default, detect() filtered to the region.
  virtual std::vector<cv::Rect> detect_near(const cv::Mat& frame, const PixelLayout& layout, const cv::Rect& region,
                                            double face_width);
  // The name make_detector() knows this detector by; empty for detectors it
  // does not make (a test's, an application's own).
  virtual std::string name() const { return ""; }
};

// A detector whose boxes come with scores (the cascades, the CNN, dlib's HOG):
// it implements detect_scored(), and detect() is those boxes.
class ScoringFaceDetector : public FaceDetector {
 public:
  std::vector<cv::Rect> detect(const cv::Mat& frame, const PixelLayout& layout) final;
  std::vector<Detection> detect_scored(const cv::Mat& frame, const PixelLayout& layout) override = 0;
};

// A detector that cannot be made here: its cascade or network file is
// missing or unreadable, or this build lacks the library it needs. The
// message says where it looked and how to get it.
class DetectorUnavailable : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Detector names.
inline const char* const kHaarCascade = "haarcascade_frontalface_alt2.xml";
inline const char* const kLbpCascade = "lbpcascade_frontalface_improved.xml";
inline const char* const kCnnDetector = "fr_detect.onnx";
inline const char* const kHogDetector = "dlib-hog";

// The detectors in the order the tracker prefers them, best first, as the
// measurements in docs/results.md ("Detection") rank them.
const std::vector<std::string>& detector_preference();

// Whether this build can make `name`'s kind of detector at all (dlib-hog
// needs a build with dlib); says nothing about whether its file is there.
bool detector_supported(const std::string& name);

// The settings a detector runs with unless told otherwise (its calibration
// fields zero): a cascade file name (*.xml, in the cascade folder),
// fr_detect.onnx (or another path to that network), or dlib-hog. Throws
// std::invalid_argument for a name that is none of these.
DetectorCalibration default_detector_settings(const std::string& name);

// Makes the detector `settings.detector` names, run with `settings`. Throws
// DetectorUnavailable (file missing, unreadable or not that network; no
// dlib in this build) or std::invalid_argument (unknown name).
std::unique_ptr<FaceDetector> make_detector(const DetectorCalibration& settings, const std::string& cascade_dir = "");
// The same with default_detector_settings(name).
std::unique_ptr<FaceDetector> make_detector(const std::string& name);

// The detector a tracker uses for a model: `wanted` if given, else the first
// of detector_preference() that the model has a calibration for and that can
// be made here, then the model's other calibrations in their order (so a
// model trained with the CNN falls back to its cascade when the network file
// is missing). Throws DetectorUnavailable saying why each candidate failed.
struct ChosenDetector {
  std::unique_ptr<FaceDetector> detector;
  DetectorCalibration calibration;
};
ChosenDetector make_detector_for(const FittingData& fitting, const std::string& wanted = "");

// The cascade folder: $AAM_CASCADE_DIR if set, else the one configured at
// build time (/usr/share/opencv4 on Debian).
std::string default_cascade_dir();
// Full path of a cascade file: tries haarcascades/ and lbpcascades/.
std::string find_cascade(const std::string& cascade_dir, const std::string& name);

// The folders a network file is looked for in, in order: $AAM_DETECTOR_DIR
// (if set), the asset cache ${XDG_CACHE_HOME:-$HOME/.cache}/aamfaceswap that
// scripts/fetch-asset.sh fills, and the installed data folder
// (<datadir>/aamfaceswap/detectors).
std::vector<std::string> detector_search_path();
// The full path of a network file (a name with a folder in it is taken as
// it is). Throws DetectorUnavailable naming every folder it looked in and the
// command that fetches the file.
std::string find_detector_file(const std::string& name);

class CascadeDetector : public ScoringFaceDetector {
 public:
  // Throws DetectorUnavailable naming the file if the cascade cannot be loaded.
  explicit CascadeDetector(const DetectorCalibration& settings, const std::string& cascade_dir = default_cascade_dir());
  std::vector<Detection> detect_scored(const cv::Mat& frame, const PixelLayout& layout) override;
  // Searches only the region, shrunk so the face is small, over a narrow
  // range of sizes: a fraction of the cost of a full detection.
  std::vector<cv::Rect> detect_near(const cv::Mat& frame, const PixelLayout& layout, const cv::Rect& region,
                                    double face_width) override;
  std::string name() const override { return settings_.detector; }

 private:
  DetectorCalibration settings_;
  cv::CascadeClassifier classifier_;
  cv::Mat small_;
};

// Detections sorted largest box first (ties: higher score first).
void sort_largest_first(std::vector<Detection>& detections);
// Greedy non-maximum suppression: of boxes overlapping by more than
// `overlap` (intersection over union), only the highest-scoring is kept.
std::vector<Detection> suppress_overlaps(const std::vector<Detection>& detections, double overlap);

// The detector box that belongs to an annotated face (centre within a third
// of the face size, width between 0.4 and 2 face sizes), or null.
const cv::Rect* box_of_face(const std::vector<cv::Rect>& boxes, const Shape& face);

}  // namespace aam
