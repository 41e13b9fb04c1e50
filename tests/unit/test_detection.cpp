// Face detectors without the shared data: the factory, where network files
// are found and the errors when they are not, decoding and merging the CNN's
// boxes, the CNN on synthetic pictures (skipped without its network file),
// the tracker's choice among a model's calibrations, and the calibration
// list in model files (including those written before it was a list).
#include <gtest/gtest.h>
#include <zlib.h>

#include <cstdlib>
#include <cstring>
#include <fstream>
#include <opencv2/imgproc.hpp>

#include "aam/binary_io.h"
#include "aam/cnn_detector.h"
#include "aam/detector.h"
#include "aam/fitter_training.h"
#include "aam/model_builder.h"
#include "aam/model_io.h"
#include "aam/tracker.h"
#include "aam/version.h"
#include "test_support.h"

using namespace aam;
using testing_support::TempDir;

namespace {

// Sets (or, with nullptr, unsets) an environment variable for a scope.
class ScopedEnv {
 public:
  ScopedEnv(const char* name, const char* value) : name_(name) {
    if (const char* old = std::getenv(name)) old_ = old, had_ = true;
    if (value)
      setenv(name, value, 1);
    else
      unsetenv(name);
  }
  ~ScopedEnv() {
    if (had_)
      setenv(name_.c_str(), old_.c_str(), 1);
    else
      unsetenv(name_.c_str());
  }

 private:
  std::string name_, old_;
  bool had_ = false;
};

// Every place a network file is looked for points at empty folders.
struct NoNetworkHere {
  TempDir dir;
  ScopedEnv detector_dir{"AAM_DETECTOR_DIR", dir.file("detectors").c_str()};
  ScopedEnv cache{"XDG_CACHE_HOME", dir.file("cache").c_str()};
};

bool mentions(const std::exception& e, const std::string& words) {
  return std::string(e.what()).find(words) != std::string::npos;
}

}  // namespace

TEST(DetectorFactory, KnowsItsDetectorsAndRefusesOthers) {
  EXPECT_EQ(default_detector_settings(kHaarCascade).detection_width, 200);
  EXPECT_EQ(default_detector_settings(kCnnDetector).score_threshold, 0.65);
  EXPECT_EQ(default_detector_settings(kCnnDetector).overlap_threshold, 0.4);
  EXPECT_EQ(default_detector_settings(kCnnDetector).tiles, 1);
  EXPECT_EQ(default_detector_settings("haarcascade_frontalface_default.xml").detector,
            "haarcascade_frontalface_default.xml");
  try {
    default_detector_settings("yolo");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_TRUE(mentions(e, "unknown face detector 'yolo'")) << e.what();
    EXPECT_TRUE(mentions(e, kCnnDetector)) << e.what();
  }
  EXPECT_THROW(make_detector("yolo"), std::invalid_argument);
  // The preference puts the measured best first and knows every candidate.
  const auto& order = detector_preference();
  ASSERT_EQ(order.size(), 4u);
  EXPECT_EQ(order.front(), kCnnDetector);
  EXPECT_EQ(order[1], kHaarCascade);
  EXPECT_EQ(detector_supported(kHogDetector), AAM_HAVE_DLIB != 0);
}

TEST(DetectorFactory, MakesTheCascadesByName) {
  for (const char* name : {kHaarCascade, kLbpCascade}) {
    const auto d = make_detector(name);
    EXPECT_EQ(d->name(), name);
    const cv::Mat flat(240, 320, CV_8UC3, cv::Scalar(90, 90, 90));
    EXPECT_TRUE(d->detect(flat, PixelLayout::bgr()).empty()) << name;
  }
  DetectorCalibration missing = default_detector_settings(kHaarCascade);
  try {
    make_detector(missing, "/nonexistent");
    FAIL();
  } catch (const DetectorUnavailable& e) {
    EXPECT_TRUE(mentions(e, "/nonexistent/" + std::string(kHaarCascade))) << e.what();
  }
}

TEST(DetectorFactory, HogDetectorOnlyWithDlib) {
  if (!detector_supported(kHogDetector)) {
    try {
      make_detector(kHogDetector);
      FAIL();
    } catch (const DetectorUnavailable& e) {
      EXPECT_TRUE(mentions(e, "dlib")) << e.what();
    }
    return;
  }
  const auto d = make_detector(kHogDetector);
  EXPECT_EQ(d->name(), kHogDetector);
  const cv::Mat flat(240, 320, CV_8UC3, cv::Scalar(90, 90, 90));
  EXPECT_TRUE(d->detect(flat, PixelLayout::bgr()).empty());
  const cv::Mat tiny(40, 40, CV_8UC3, cv::Scalar(90, 90, 90));
  EXPECT_TRUE(d->detect(tiny, PixelLayout::bgr()).empty()) << "smaller than dlib's window: nothing, no crash";
}

TEST(DetectorFiles, LookedForInTheEnvironmentThenTheCache) {
  TempDir tmp;
  std::filesystem::create_directories(tmp.path() / "mine");
  std::filesystem::create_directories(tmp.path() / "cache" / "aamfaceswap");
  std::ofstream(tmp.file("mine/net.onnx")) << "x";
  std::ofstream(tmp.file("cache/aamfaceswap/net.onnx")) << "x";
  std::ofstream(tmp.file("cache/aamfaceswap/other.onnx")) << "x";
  {
    ScopedEnv d("AAM_DETECTOR_DIR", tmp.file("mine").c_str());
    ScopedEnv c("XDG_CACHE_HOME", tmp.file("cache").c_str());
    const auto path = detector_search_path();
    ASSERT_GE(path.size(), 3u);
    EXPECT_EQ(path[0], tmp.file("mine"));
    EXPECT_EQ(path[1], tmp.file("cache/aamfaceswap"));
    EXPECT_EQ(path.back(), AAM_DETECTOR_INSTALL_DIR);
    EXPECT_EQ(find_detector_file("net.onnx"), tmp.file("mine/net.onnx"));
    EXPECT_EQ(find_detector_file("other.onnx"), tmp.file("cache/aamfaceswap/other.onnx"));
    EXPECT_EQ(find_detector_file(tmp.file("mine/net.onnx")), tmp.file("mine/net.onnx")) << "a path is taken as it is";
  }
  {
    ScopedEnv d("AAM_DETECTOR_DIR", nullptr);
    ScopedEnv c("XDG_CACHE_HOME", nullptr);
    ScopedEnv h("HOME", tmp.path().c_str());
    EXPECT_EQ(detector_search_path()[0], (tmp.path() / ".cache" / "aamfaceswap").string());
  }
}

TEST(DetectorFiles, AMissingNetworkSaysWhereItLookedAndHowToFetchIt) {
  NoNetworkHere none;
  try {
    find_detector_file(kCnnDetector);
    FAIL();
  } catch (const DetectorUnavailable& e) {
    EXPECT_TRUE(mentions(e, none.dir.file("detectors"))) << e.what();
    EXPECT_TRUE(mentions(e, none.dir.file("cache") + "/aamfaceswap")) << e.what();
    EXPECT_TRUE(mentions(e, AAM_DETECTOR_INSTALL_DIR)) << e.what();
    EXPECT_TRUE(mentions(e, "bash scripts/fetch-asset.sh fr_detect.onnx")) << e.what();
  }
  EXPECT_THROW(make_detector(kCnnDetector), DetectorUnavailable);
  EXPECT_THROW(find_detector_file("/no/such/folder/fr_detect.onnx"), DetectorUnavailable);
}

TEST(CnnDetector, AFileThatIsNotTheNetworkIsAClearError) {
  TempDir tmp;
  std::ofstream(tmp.file("fr_detect.onnx")) << "this is not a network";
  ScopedEnv d("AAM_DETECTOR_DIR", tmp.path().c_str());
  try {
    make_detector(kCnnDetector);
    FAIL();
  } catch (const DetectorUnavailable& e) {
    EXPECT_TRUE(mentions(e, tmp.file("fr_detect.onnx"))) << e.what();
  }
}

TEST(CnnDetector, DecodesScoresAndBoxesOntoTheArea) {
  // Three anchors: a face, a background box, a face below the threshold.
  cv::Mat scores = (cv::Mat_<float>(3, 2) << 0.1f, 0.9f, 0.95f, 0.05f, 0.4f, 0.6f);
  cv::Mat boxes = (cv::Mat_<float>(3, 4) << 0.25f, 0.5f, 0.5f, 1.0f, 0, 0, 1, 1, 0.1f, 0.1f, 0.3f, 0.2f);
  const cv::Rect area(100, 50, 400, 200);
  auto found = decode_face_boxes(scores, boxes, area, 0.65);
  ASSERT_EQ(found.size(), 1u);
  EXPECT_EQ(found[0].box, cv::Rect(200, 150, 100, 100));
  EXPECT_FLOAT_EQ(found[0].score, 0.9f);
  found = decode_face_boxes(scores, boxes, area, 0.5);
  ASSERT_EQ(found.size(), 2u) << "a lower threshold keeps the weaker face";
  // 80 × 20 at (140, 70): the square of that area (40 × 40) about its centre (180, 80).
  EXPECT_EQ(found[1].box, cv::Rect(160, 60, 40, 40));
  // The network's own shapes (1 × N × 2, 1 × N × 4) read the same.
  const int s3[] = {1, 3, 2}, b3[] = {1, 3, 4};
  EXPECT_EQ(decode_face_boxes(cv::Mat(3, s3, CV_32F, scores.data), cv::Mat(3, b3, CV_32F, boxes.data), area, 0.65)[0].box,
            cv::Rect(200, 150, 100, 100));
  // Degenerate boxes are dropped; mismatched outputs are refused.
  cv::Mat flipped = (cv::Mat_<float>(1, 4) << 0.5f, 0.5f, 0.4f, 0.6f);
  EXPECT_TRUE(decode_face_boxes(scores.row(0), flipped, area, 0.5).empty());
  EXPECT_THROW(decode_face_boxes(scores, boxes.rowRange(0, 2), area, 0.5), std::invalid_argument);
}

TEST(CnnDetector, TilesCoverTheFrameAndOverlap) {
  EXPECT_EQ(detection_areas({720, 576}, 1), std::vector<cv::Rect>{cv::Rect(0, 0, 720, 576)});
  const auto areas = detection_areas({720, 576}, 2);
  ASSERT_EQ(areas.size(), 5u);
  EXPECT_EQ(areas[0], cv::Rect(0, 0, 720, 576));
  cv::Mat covered(576, 720, CV_8U, cv::Scalar(0));
  for (size_t k = 1; k < areas.size(); ++k) {
    EXPECT_EQ(areas[k] & cv::Rect(0, 0, 720, 576), areas[k]) << "inside the frame";
    EXPECT_EQ(areas[k].width, 450);
    covered(areas[k]) += 1;
  }
  EXPECT_EQ(cv::countNonZero(covered == 0), 0) << "the tiles cover the frame";
  EXPECT_GT(cv::countNonZero(covered > 1), 0) << "and overlap";
}

TEST(Detections, OverlapsAreSuppressedByScoreAndSortedBySize) {
  const std::vector<Detection> found{{cv::Rect(0, 0, 100, 100), 0.7},
                                     {cv::Rect(10, 0, 100, 100), 0.9},  // IoU with the first: 0.82
                                     {cv::Rect(300, 0, 50, 50), 0.8},
                                     {cv::Rect(48, 0, 100, 100), 0.75}};  // IoU with the second: 0.45
  auto kept = suppress_overlaps(found, 0.4);
  ASSERT_EQ(kept.size(), 2u);
  EXPECT_EQ(kept[0].score, 0.9);
  EXPECT_EQ(kept[1].score, 0.8);
  kept = suppress_overlaps(found, 0.5);
  ASSERT_EQ(kept.size(), 3u) << "a looser threshold keeps the box overlapping by 0.45";
  sort_largest_first(kept);
  EXPECT_EQ(kept[0].score, 0.9) << "equal sizes: the higher score first";
  EXPECT_EQ(kept[1].score, 0.75);
  EXPECT_EQ(kept[2].box.width, 50);
  EXPECT_TRUE(suppress_overlaps({}, 0.4).empty());
}

// The network itself, on pictures without faces: skipped without its file.
TEST(CnnDetector, RunsOnEveryLayoutAndScalesBoxesToTheFrame) {
  std::string why;
  if (testing_support::detector_network_path(&why).empty()) GTEST_SKIP() << why;
  const cv::Mat flat(576, 720, CV_8UC3, cv::Scalar(127, 127, 127));
  const auto cnn = make_detector(kCnnDetector);
  EXPECT_EQ(cnn->name(), kCnnDetector);
  EXPECT_TRUE(cnn->detect(flat, PixelLayout::bgr()).empty()) << "no face in a grey frame";

  // At threshold 0 every anchor box is a candidate: the boxes show the
  // layout handling and the scaling, though there is no face.
  DetectorCalibration all = default_detector_settings(kCnnDetector);
  all.score_threshold = 0;
  const auto loose = make_detector(all);
  const cv::Mat picture = testing_support::synthetic_texture_image(640, 480, 3);
  const auto bgr = loose->detect_scored(picture, PixelLayout::bgr());
  ASSERT_FALSE(bgr.empty());
  for (size_t k = 1; k < bgr.size(); ++k) EXPECT_GE(bgr[k - 1].box.area(), bgr[k].box.area()) << "largest first";
  for (const auto& d : bgr) {
    EXPECT_GE(d.score, 0.0);
    EXPECT_LE(d.score, 1.0);
  }
  cv::Mat rgb, bgra, grey;
  cv::cvtColor(picture, rgb, cv::COLOR_BGR2RGB);
  cv::cvtColor(picture, bgra, cv::COLOR_BGR2BGRA);
  auto same = [&](const std::vector<Detection>& other, const char* what) {
    ASSERT_EQ(other.size(), bgr.size()) << what;
    for (size_t k = 0; k < bgr.size(); ++k) {
      EXPECT_EQ(other[k].box, bgr[k].box) << what;
      EXPECT_NEAR(other[k].score, bgr[k].score, 1e-5) << what;
    }
  };
  same(loose->detect_scored(rgb, PixelLayout::rgb()), "RGB");
  same(loose->detect_scored(bgra, PixelLayout{4, 2, 1, 0}), "BGRA");
  EXPECT_THROW(loose->detect_scored(bgra, PixelLayout::bgr()), std::invalid_argument) << "layout does not match";

  // The same picture at twice the size: the best box is twice as large.
  cv::Mat big;
  cv::resize(picture, big, cv::Size(), 2, 2, cv::INTER_LINEAR);
  auto best = [](const std::vector<Detection>& v) {
    return *std::max_element(v.begin(), v.end(), [](const Detection& a, const Detection& b) { return a.score < b.score; });
  };
  const cv::Rect a = best(bgr).box, b = best(loose->detect_scored(big, PixelLayout::bgr())).box;
  EXPECT_NEAR(b.x, 2 * a.x, 6);
  EXPECT_NEAR(b.y, 2 * a.y, 6);
  EXPECT_NEAR(b.width, 2 * a.width, 6);
  EXPECT_EQ(b.height, b.width) << "square boxes";

  // A region search reports boxes in frame coordinates near the region.
  const cv::Rect region(200, 100, 240, 240);
  for (const auto& r : loose->detect_near(picture, PixelLayout::bgr(), region, 120)) {
    EXPECT_GT(r.width, 0.4 * 120);
    EXPECT_LT(r.width, 2.5 * 120);
    EXPECT_GT((r & region).area(), 0) << "box " << r << " is near the region";
  }
  // Tiles see smaller faces: their smallest anchors are smaller in the frame.
  auto narrowest = [](const std::vector<cv::Rect>& v) {
    int w = 1 << 30;
    for (const auto& r : v) w = std::min(w, r.width);
    return w;
  };
  all.tiles = 2;
  const int whole = narrowest(loose->detect(picture, PixelLayout::bgr()));
  const int tiled = narrowest(make_detector(all)->detect(picture, PixelLayout::bgr()));
  EXPECT_LT(tiled, 0.8 * whole) << "narrowest box " << tiled << " with tiles, " << whole << " without";
}

namespace {

// A small model with fitting data, calibrated (without running detectors)
// for the Haar cascade and the CNN.
const Model& calibrated_model() {
  static const Model model = [] {
    TempDir dir;
    const auto images = testing_support::write_synthetic_dataset(dir.path(), 12, 5);
    Model m = testing_support::small_model_of(images, 4);
    FitterTrainingOptions fo;
    fo.stage_widths = {16};
    fo.samples_per_image = 2;
    fo.quality_width = 16;
    fo.quality_modes = 4;
    DetectorCalibration haar = default_detector_settings(kHaarCascade);
    haar.scale_ratio = 0.4, haar.scale_sd = 0.05, haar.offset_sd = 0.04, haar.rotation_sd = 0.06;
    DetectorCalibration cnn = default_detector_settings(kCnnDetector);
    cnn.scale_ratio = 0.35, cnn.offset_y = 0.1, cnn.scale_sd = 0.07, cnn.offset_sd = 0.03, cnn.rotation_sd = 0.1;
    cnn.score_threshold = 0.8, cnn.tiles = 2;
    fo.calibrations = {haar, cnn};
    m.fitting = train_fitting(m, images, fo);
    return m;
  }();
  return model;
}

class NamedDetector : public FaceDetector {
 public:
  explicit NamedDetector(std::string name) : name_(std::move(name)) {}
  std::vector<cv::Rect> detect(const cv::Mat&, const PixelLayout&) override { return {}; }
  std::string name() const override { return name_; }

 private:
  std::string name_;
};

}  // namespace

TEST(DetectorCalibrations, TrainingKeepsOnePerDetectorAndStartsAsWideAsTheWidest) {
  const FittingData& fd = *calibrated_model().fitting;
  ASSERT_EQ(fd.calibrations.size(), 2u);
  EXPECT_EQ(fd.calibrations[0].detector, kHaarCascade);
  EXPECT_EQ(fd.calibrations[1].detector, kCnnDetector);
  EXPECT_EQ(fd.calibrations[1].training_images, 12);
  ASSERT_NE(fd.calibration_for(kCnnDetector), nullptr);
  EXPECT_EQ(fd.calibration_for(kCnnDetector)->scale_ratio, 0.35);
  EXPECT_EQ(fd.calibration_for(kLbpCascade), nullptr);
  const DetectorCalibration w = widest_spread(fd.calibrations);
  EXPECT_EQ(w.scale_sd, 0.07);
  EXPECT_EQ(w.offset_sd, 0.04);
  EXPECT_EQ(w.rotation_sd, 0.1);
}

TEST(DetectorCalibrations, TrainingRefusesADetectorAskedForTwiceOrUnknown) {
  FitterTrainingOptions fo;
  fo.detectors = {kHaarCascade, kHaarCascade};
  TempDir dir;
  const auto images = testing_support::write_synthetic_dataset(dir.path(), 3, 9);
  const Model& m = calibrated_model();
  EXPECT_THROW(calibrate_detectors(m, images, fo), std::invalid_argument);
  fo.detectors = {"nonsense"};
  EXPECT_THROW(calibrate_detectors(m, images, fo), std::invalid_argument);
  // Asked for explicitly, a missing network is an error, not a silent skip.
  NoNetworkHere none;
  fo.detectors = {kHaarCascade, kCnnDetector};
  EXPECT_THROW(calibrate_detectors(m, images, fo), DetectorUnavailable);
  EXPECT_EQ(default_training_detectors(), std::vector<std::string>{kHaarCascade}) << "no network: the cascade only";
}

TEST(DetectorCalibrations, TheTrackerFallsBackToTheCascadeWithoutTheNetwork) {
  const auto model = std::make_shared<const Model>(calibrated_model());
  {
    NoNetworkHere none;
    const ChosenDetector c = make_detector_for(*model->fitting);
    EXPECT_EQ(c.detector->name(), kHaarCascade) << "without the network, the cascade";
    EXPECT_EQ(c.calibration.detector, kHaarCascade);
    Tracker t(model);
    EXPECT_EQ(t.detector().name(), kHaarCascade);
    EXPECT_EQ(t.calibration().scale_ratio, 0.4);
    EXPECT_EQ(t.confirmer(), nullptr) << "the cascade confirms faces itself";
    try {
      make_detector_for(*model->fitting, kCnnDetector);
      FAIL() << "asked for by name, the CNN does not fall back";
    } catch (const DetectorUnavailable& e) {
      EXPECT_TRUE(mentions(e, "fetch-asset.sh")) << e.what();
    }
    // A model calibrated for the CNN alone cannot track here, and says why.
    Model cnn_only = *model;
    cnn_only.fitting->calibrations.erase(cnn_only.fitting->calibrations.begin());
    try {
      make_detector_for(*cnn_only.fitting);
      FAIL();
    } catch (const DetectorUnavailable& e) {
      EXPECT_TRUE(mentions(e, "fr_detect.onnx")) << e.what();
    }
  }
  try {
    make_detector_for(*model->fitting, kLbpCascade);
    FAIL();
  } catch (const DetectorUnavailable& e) {
    EXPECT_TRUE(mentions(e, "no calibration for the face detector " + std::string(kLbpCascade))) << e.what();
  }
  TrackerOptions o;
  o.detector = kHaarCascade;
  EXPECT_EQ(Tracker(model, o).calibration().detector, kHaarCascade);
  // A given detector is read with the calibration of its name, else the first.
  EXPECT_EQ(Tracker(model, std::make_unique<NamedDetector>(kCnnDetector)).calibration().scale_ratio, 0.35);
  EXPECT_EQ(Tracker(model, std::make_unique<NamedDetector>("")).calibration().detector, kHaarCascade);
}

TEST(DetectorCalibrations, TheTrackerPrefersTheCnnWhenItsNetworkIsHere) {
  std::string why;
  if (testing_support::detector_network_path(&why).empty()) GTEST_SKIP() << why;
  const auto model = std::make_shared<const Model>(calibrated_model());
  const ChosenDetector best = make_detector_for(*model->fitting);
  EXPECT_EQ(best.detector->name(), kCnnDetector) << "with the network, the CNN";
  EXPECT_EQ(best.calibration.tiles, 2);
  Tracker cnn(model);
  EXPECT_EQ(cnn.calibration().score_threshold, 0.8);
  ASSERT_NE(cnn.confirmer(), nullptr) << "the CNN's tracker confirms faces with the cascade first";
  EXPECT_EQ(cnn.confirmer()->name(), kHaarCascade);
  TrackerOptions alone;
  alone.confirm_with_cascade = false;
  EXPECT_EQ(Tracker(model, alone).confirmer(), nullptr);
}

namespace {

// Reads the container of a model file: header version and sections.
struct Container {
  uint32_t version = 0;
  std::vector<std::pair<std::string, std::vector<uint8_t>>> sections;
};

Container split(const std::vector<uint8_t>& bytes) {
  Container c;
  uint32_t count;
  std::memcpy(&c.version, bytes.data() + 8, 4);
  std::memcpy(&count, bytes.data() + 12, 4);
  size_t at = 24;
  for (uint32_t k = 0; k < count; ++k) {
    uint64_t length;
    std::memcpy(&length, bytes.data() + at + 8, 8);
    c.sections.emplace_back(std::string(reinterpret_cast<const char*>(bytes.data() + at), 4),
                            std::vector<uint8_t>(bytes.data() + at + 16, bytes.data() + at + 16 + length));
    at += 16 + length;
  }
  return c;
}

std::vector<uint8_t> join(const Container& c) {
  ByteWriter out;
  out.raw("AAMMODEL", 8);
  out.u32(c.version);
  out.u32(static_cast<uint32_t>(c.sections.size()));
  uint64_t total = 24;
  for (const auto& s : c.sections) total += 16 + s.second.size();
  out.u64(total);
  for (const auto& [tag, payload] : c.sections) {
    out.raw(tag.data(), 4);
    out.u32(static_cast<uint32_t>(crc32(crc32(0, Z_NULL, 0), payload.data(), static_cast<uInt>(payload.size()))));
    out.u64(payload.size());
    out.raw(payload.data(), payload.size());
  }
  return out.bytes();
}

std::vector<uint8_t>& fitd(Container& c) {
  for (auto& s : c.sections)
    if (s.first == "FITD") return s.second;
  throw std::runtime_error("no FITD");
}

// Bytes of the version-2 calibration list (docs/model-format.md).
size_t list_size(const std::vector<DetectorCalibration>& list) {
  size_t n = 4;
  for (const auto& d : list) n += 4 + d.detector.size() + 8 + 8 + 4 + 8 + 8 + 8 + 4 + 6 * 8 + 4 + 4;
  return n;
}

Model load_bytes(const std::vector<uint8_t>& bytes) { return parse_model(bytes.data(), bytes.size(), "test.aam"); }

}  // namespace

TEST(DetectorCalibrations, ModelFilesHoldTheListAndStillReadVersionOne) {
  const Model& m = calibrated_model();
  const std::vector<uint8_t> bytes = serialise_model(m);
  Container c = split(bytes);
  // A model of grey features is written in version 2 (the list's version).
  EXPECT_EQ(c.version, kOldestWrittenFormatVersion);
  const Model r = load_bytes(bytes);
  ASSERT_EQ(r.fitting->calibrations.size(), 2u);
  const DetectorCalibration &a = m.fitting->calibrations[1], &b = r.fitting->calibrations[1];
  EXPECT_EQ(b.detector, a.detector);
  EXPECT_EQ(b.score_threshold, a.score_threshold);
  EXPECT_EQ(b.overlap_threshold, a.overlap_threshold);
  EXPECT_EQ(b.tiles, a.tiles);
  EXPECT_EQ(b.scale_ratio, a.scale_ratio);
  EXPECT_EQ(b.offset_y, a.offset_y);
  EXPECT_EQ(b.rotation_sd, a.rotation_sd);

  // A version-1 file, as written before the list: one cascade calibration at
  // the end of FITD, without the CNN's settings.
  const DetectorCalibration& haar = m.fitting->calibrations[0];
  std::vector<uint8_t>& f = fitd(c);
  f.resize(f.size() - list_size(m.fitting->calibrations));
  ByteWriter v1;
  v1.str(haar.detector);
  v1.f64(haar.detection_width);
  v1.f64(haar.scale_factor);
  v1.u32(static_cast<uint32_t>(haar.min_neighbours));
  v1.f64(haar.min_face_fraction);
  for (double v : {haar.scale_ratio, haar.offset_x, haar.offset_y, haar.scale_sd, haar.offset_sd, haar.rotation_sd}) v1.f64(v);
  v1.u32(static_cast<uint32_t>(haar.calibration_images));
  v1.u32(static_cast<uint32_t>(haar.training_images));
  f.insert(f.end(), v1.bytes().begin(), v1.bytes().end());
  c.version = 1;
  const Model old = load_bytes(join(c));
  ASSERT_EQ(old.fitting->calibrations.size(), 1u);
  EXPECT_EQ(old.fitting->calibrations[0].detector, kHaarCascade);
  EXPECT_EQ(old.fitting->calibrations[0].scale_ratio, haar.scale_ratio);
  EXPECT_EQ(old.fitting->calibrations[0].rotation_sd, haar.rotation_sd);
  EXPECT_EQ(old.fitting->calibrations[0].tiles, 1);
  EXPECT_EQ(old.fitting->stages[0].weights, m.fitting->stages[0].weights);
  // The same bytes claiming version 2 do not parse as a list.
  c.version = 2;
  EXPECT_THROW(load_bytes(join(c)), ModelFileError);
}

TEST(DetectorCalibrations, ABadListIsRefusedNamingTheProblem) {
  auto expect_rejected = [](Model bad, const std::string& words) {
    try {
      load_bytes(serialise_model(bad));
      ADD_FAILURE() << "accepted: " << words;
    } catch (const ModelFileError& e) {
      EXPECT_TRUE(mentions(e, "section FITD")) << e.what();
      EXPECT_TRUE(mentions(e, words)) << e.what();
    }
  };
  Model bad = calibrated_model();
  bad.fitting->calibrations[1].detector = kHaarCascade;
  expect_rejected(bad, "two calibrations of " + std::string(kHaarCascade));
  bad = calibrated_model();
  bad.fitting->calibrations.clear();
  expect_rejected(bad, "number of detector calibrations 0");
  bad = calibrated_model();
  bad.fitting->calibrations[1].tiles = 0;
  expect_rejected(bad, "tile count");
  bad = calibrated_model();
  bad.fitting->calibrations[1].overlap_threshold = 1.5;
  expect_rejected(bad, "overlap threshold");
  bad = calibrated_model();
  bad.fitting->calibrations[1].scale_ratio = std::nan("");
  expect_rejected(bad, "NaN");
}
