// Detection benchmark: the face detector candidates side by side, to choose
// the tracker's default (docs/results.md, "Detection"). For each it prints
//   - recall on the 250 HELEN stills (the annotated face counts as found when
//     a box matches it as box_of_face decides), split by head yaw estimated
//     from the annotated landmarks (head_yaw_degrees);
//   - recall on small faces: the HELEN photos shrunk so that the face is N
//     pixels wide, on a mid-grey 720 × 576 frame;
//   - false detections per image on single-person pictures (every 10th
//     Talking Face and webcam frame, the IMM pictures): any box that is not
//     the one face;
//   - time per 720 × 576 detection on one core (Talking Face frames): wall
//     time, median and 95th percentile, and the thread's CPU time, median and
//     least (what a detection costs when other work shares the machine).
// Prints figures; fails only on missing data or a crash.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <time.h>

#include "aam/cnn_detector.h"
#include "aam/detector.h"
#include "aam/statistics.h"
#include "data_sets.h"
#include "test_support.h"

using namespace aam;
using namespace testing_support;

namespace {

struct Picture {
  cv::Mat image;
  Shape face;
  double yaw = 0;  // degrees, HELEN only
};

std::vector<Picture> load(const std::vector<TrainingImage>& set, int every, bool with_yaw) {
  std::vector<Picture> out;
  for (size_t i = 0; i < set.size(); i += every) {
    Picture p;
    p.image = cv::imread(set[i].image_path, cv::IMREAD_COLOR);
    if (p.image.empty()) throw std::runtime_error(set[i].image_path + ": cannot read");
    p.face = set[i].shape;
    if (with_yaw) p.yaw = head_yaw_degrees(p.face, p.image.size());
    out.push_back(std::move(p));
  }
  return out;
}

// The picture shrunk so that its face is `width` pixels wide (landmark
// extent), pasted with the face at the centre of a mid-grey 720 × 576 frame.
Picture small_face(const Picture& p, double width) {
  const double face_width = p.face.col(0).maxCoeff() - p.face.col(0).minCoeff();
  const double s = width / face_width;
  cv::Mat shrunk;
  cv::resize(p.image, shrunk, cv::Size(), s, s, cv::INTER_AREA);
  Picture out;
  out.image = cv::Mat(576, 720, CV_8UC3, cv::Scalar(127, 127, 127));
  const double sx = static_cast<double>(shrunk.cols) / p.image.cols, sy = static_cast<double>(shrunk.rows) / p.image.rows;
  out.face = p.face;
  out.face.col(0) = (p.face.col(0).array() + 0.5) * sx - 0.5;
  out.face.col(1) = (p.face.col(1).array() + 0.5) * sy - 0.5;
  const int ox = static_cast<int>(360 - out.face.col(0).mean()), oy = static_cast<int>(288 - out.face.col(1).mean());
  const cv::Rect to = cv::Rect(ox, oy, shrunk.cols, shrunk.rows) & cv::Rect(0, 0, 720, 576);
  shrunk(cv::Rect(to.x - ox, to.y - oy, to.width, to.height)).copyTo(out.image(to));
  out.face.col(0).array() += ox;
  out.face.col(1).array() += oy;
  return out;
}

std::vector<cv::Rect> boxes_of(const std::vector<Detection>& found, double threshold) {
  std::vector<cv::Rect> boxes;
  for (const auto& d : found)
    if (d.score >= threshold) boxes.push_back(d.box);
  return boxes;
}

// What one detector found in one set of pictures.
using Found = std::vector<std::vector<Detection>>;

Found run(FaceDetector& detector, const std::vector<Picture>& set) {
  Found out;
  for (const auto& p : set) out.push_back(detector.detect_scored(p.image, PixelLayout::bgr()));
  return out;
}

struct Recall {
  int found = 0, total = 0;
  double percent() const { return total ? 100.0 * found / total : 0; }
};

Recall recall(const std::vector<Picture>& set, const Found& found, double threshold, double yaw_lo = -1,
              double yaw_hi = 1e9) {
  Recall r;
  for (size_t i = 0; i < set.size(); ++i) {
    const double a = std::abs(set[i].yaw);
    if (yaw_lo >= 0 && (a < yaw_lo || a >= yaw_hi)) continue;
    ++r.total;
    const auto boxes = boxes_of(found[i], threshold);
    r.found += box_of_face(boxes, set[i].face) != nullptr;
  }
  return r;
}

// False detections: boxes that are not the one face (a second box on it counts).
struct Falses {
  int boxes = 0, images = 0, misses = 0;
  double per_image() const { return images ? static_cast<double>(boxes) / images : 0; }
};

Falses falses(const std::vector<Picture>& set, const Found& found, double threshold) {
  Falses f;
  for (size_t i = 0; i < set.size(); ++i) {
    const auto boxes = boxes_of(found[i], threshold);
    const bool on_face = box_of_face(boxes, set[i].face) != nullptr;
    f.boxes += static_cast<int>(boxes.size()) - (on_face ? 1 : 0);
    f.misses += !on_face;
    ++f.images;
  }
  return f;
}

// CPU time of this thread, in ms: what a detection costs on one core, less
// sensitive than wall time to other work on a shared machine.
double thread_cpu_ms() {
  timespec t;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return t.tv_sec * 1e3 + t.tv_nsec * 1e-6;
}

struct Candidate {
  std::string label;
  DetectorCalibration settings;
};

}  // namespace

int main() {
  const std::string data = require_shared_data({"ibug_300w_helen_testset", "fgnet_talking_face", "webcam_cap12", "imm_face_db"});
  require_detector_network();
  cv::setNumThreads(1);  // every figure is for one core

  const auto helen = load(load_annotated(data + "/ibug_300w_helen_testset", "", scheme_by_name("ibug68")), 1, true);
  const auto talking = load(load_annotated(data + "/fgnet_talking_face/images", data + "/fgnet_talking_face/points_ibug68_dlib",
                                           scheme_by_name("ibug68")),
                            10, false);
  const auto webcam = load(load_annotated(data + "/webcam_cap12/frames", data + "/webcam_cap12/points_ibug68_dlib",
                                          scheme_by_name("ibug68")),
                           10, false);
  const auto imm = load(load_annotated(data + "/imm_face_db", "", scheme_by_name("imm58")), 1, false);
  const std::vector<double> small_widths{24, 32, 48, 64};
  std::vector<std::vector<Picture>> small(small_widths.size());
  for (size_t w = 0; w < small_widths.size(); ++w)
    for (const auto& p : helen) small[w].push_back(small_face(p, small_widths[w]));

  std::vector<Candidate> candidates{{kHaarCascade, default_detector_settings(kHaarCascade)},
                                    {kLbpCascade, default_detector_settings(kLbpCascade)}};
  if (detector_supported(kHogDetector)) candidates.push_back({kHogDetector, default_detector_settings(kHogDetector)});
  candidates.push_back({kCnnDetector, default_detector_settings(kCnnDetector)});
  DetectorCalibration tiled = default_detector_settings(kCnnDetector);
  tiled.tiles = 2;
  candidates.push_back({std::string(kCnnDetector) + " +2x2 tiles", tiled});

  std::printf("Face detection on one core (targets: HELEN recall >= 95%%, turned faces up to 45 degrees too;\n"
              "false detections rare; <= 10 ms per 720x576 detection)\n\n");
  std::printf("HELEN stills: %zu, by |yaw| (head_yaw_degrees: generic 3D face posed on six landmarks):", helen.size());
  for (auto [lo, hi] : std::vector<std::pair<double, double>>{{0, 15}, {15, 30}, {30, 45}, {45, 1e9}})
    std::printf(" %s %d", hi > 1e8 ? ">45" : (std::to_string(int(lo)) + "-" + std::to_string(int(hi))).c_str(),
                recall(helen, Found(helen.size()), 0, lo, hi).total);
  std::printf("\nSingle-person pictures: Talking Face %zu, webcam %zu (every 10th frame), IMM %zu\n\n", talking.size(),
              webcam.size(), imm.size());
  std::printf("%-36s %7s %6s %6s %6s %6s | %-23s | %-20s | %-14s | %5s %5s | %5s %5s\n", "", "HELEN", "0-15", "15-30", "30-45",
              ">45", "small faces 24/32/48/64", "false/img TF/cam/IMM", "missed TF/cam/IMM", "ms", "p95", "cpu", "min");

  Found cnn_low_helen, cnn_low_tf, cnn_low_cam, cnn_low_imm;
  for (const auto& c : candidates) {
    std::unique_ptr<FaceDetector> det = make_detector(c.settings);
    const Found fh = run(*det, helen), ft = run(*det, talking), fc = run(*det, webcam), fi = run(*det, imm);
    std::vector<Recall> rs;
    for (size_t w = 0; w < small_widths.size(); ++w) rs.push_back(recall(small[w], run(*det, small[w]), -1e9));
    // Time: the Talking Face frames (720 × 576) three times more, after the runs above warmed up.
    std::vector<double> ms, cpu_ms;
    for (int pass = 0; pass < 3; ++pass) {
      for (const auto& p : talking) {
        const auto t0 = std::chrono::steady_clock::now();
        const double c0 = thread_cpu_ms();
        det->detect(p.image, PixelLayout::bgr());
        cpu_ms.push_back(thread_cpu_ms() - c0);
        ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
      }
    }
    const double any = -1e9;
    const Falses a = falses(talking, ft, any), b = falses(webcam, fc, any), f = falses(imm, fi, any);
    std::printf("%-36s %6.1f%% %5.1f%% %5.1f%% %5.1f%% %5.1f%% | %4.0f%% %4.0f%% %4.0f%% %4.0f%% | %.3f %.3f %.3f "
                "| %3d %3d %3d    | %5.1f %5.1f | %5.1f %5.1f\n",
                c.label.c_str(), recall(helen, fh, any).percent(), recall(helen, fh, any, 0, 15).percent(),
                recall(helen, fh, any, 15, 30).percent(), recall(helen, fh, any, 30, 45).percent(),
                recall(helen, fh, any, 45, 1e9).percent(), rs[0].percent(), rs[1].percent(), rs[2].percent(),
                rs[3].percent(), a.per_image(), b.per_image(), f.per_image(), a.misses, b.misses, f.misses,
                percentile(ms, 50), percentile(ms, 95), percentile(cpu_ms, 50), percentile(cpu_ms, 0));
  }

  // The CNN's score threshold: one run at a low threshold, judged at several
  // (a box kept by overlap suppression at a higher threshold is kept at a lower one too).
  DetectorCalibration low = default_detector_settings(kCnnDetector);
  low.score_threshold = 0.3;
  std::unique_ptr<FaceDetector> cnn = make_detector(low);
  const Found fh = run(*cnn, helen), ft = run(*cnn, talking), fc = run(*cnn, webcam), fi = run(*cnn, imm);
  std::printf("\n%s by score threshold (the package's own is 0.65)\n", kCnnDetector);
  std::printf("%-10s %7s %7s | %-20s | %s\n", "threshold", "HELEN", "30-45", "false/img TF/cam/IMM",
              "misses TF/cam/IMM");
  for (double t : {0.3, 0.5, 0.65, 0.8, 0.9, 0.95}) {
    const Falses a = falses(talking, ft, t), b = falses(webcam, fc, t), c = falses(imm, fi, t);
    std::printf("%-10.2f %6.1f%% %6.1f%% | %.3f %.3f %.3f | %d/%d %d/%d %d/%d\n", t, recall(helen, fh, t).percent(),
                recall(helen, fh, t, 30, 45).percent(), a.per_image(), b.per_image(), c.per_image(), a.misses, a.images,
                b.misses, b.images, c.misses, c.images);
  }
  return 0;
}
