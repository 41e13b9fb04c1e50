// aamtool track and aamtool eval: follow a face through a video or a folder
// of images; compare with ground truth.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>

#include "aam/dataset.h"
#include "aam/fitter_training.h"
#include "aam/landmark_io.h"
#include "aam/model_io.h"
#include "aam/tracker.h"
#include "aam/statistics.h"
#include "cli.h"
#include "commands.h"
#include "frames.h"

namespace fs = std::filesystem;

namespace aamtool {
namespace {

std::shared_ptr<const aam::Model> load_tracking_model(const std::string& path) {
  auto model = std::make_shared<const aam::Model>(aam::load_model(path));
  if (!model->fitting)
    throw std::runtime_error(path + ": the model has no fitting data; train it without --no-fitting");
  return model;
}

struct Timings {
  std::vector<double> fit, detect;
  void add(const aam::TrackResult& r) {
    if (r.fit_ms > 0) fit.push_back(r.fit_ms);
    if (r.detect_ms > 0) detect.push_back(r.detect_ms);
  }
  std::string summary() const {
    char buf[256];
    std::snprintf(buf, sizeof buf, "fitting median %.2f ms, p95 %.2f ms; detection median %.2f ms, p95 %.2f ms (%zu runs)",
                  aam::percentile(fit, 50), aam::percentile(fit, 95), aam::percentile(detect, 50), aam::percentile(detect, 95),
                  detect.size());
    return buf;
  }
};

aam::TrackerOptions tracker_options(const CommandLine& cl) {
  aam::TrackerOptions o;
  o.quality_threshold = cl.get_double("threshold", -1, -1, 1);
  o.detector = cl.get("detector");
  o.refine_eyelids = !cl.has("no-eyelids");
  return o;
}

}  // namespace

int cmd_track(int argc, char** argv) {
  CommandLine cl("track", "--model FILE --input PATH --output-dir DIR [--stills] [options]",
                 "Tracks the face in a video file or a folder of images (sorted by name, consecutive frames\n"
                 "unless --stills). Writes DIR/<image stem>.pts for images, DIR/frame_NNNNNN.pts (0-based decode\n"
                 "order) for a video, in the coordinate convention of the model's scheme; frames without a\n"
                 "tracked face get no file and are listed in DIR/lost.txt.",
                 {
                     {"model", "FILE", "model with fitting data"},
                     {"input", "PATH", "video file or folder of images"},
                     {"output-dir", "DIR", "where to write landmark files (created if missing)"},
                     {"stills", "", "detect every image afresh instead of tracking"},
                     {"range", "A:B", "only frames A to B-1 (decode order or name order)"},
                     {"threshold", "Q", "fit quality below which the face is lost (default: learnt)"},
                     {"detector", "NAME", "face detector the model is calibrated for (default: the best available)"},
                     {"no-eyelids", "", "keep the cascade's eyelids (do not run the model's eyelid regressions)"},
                 });
  if (!cl.parse(argc, argv)) return 0;
  cl.reject_positional();
  const auto model = load_tracking_model(cl.require("model"));
  const std::string out_dir = cl.require("output-dir");
  const auto [first, last] = frame_range(cl);
  FrameSource source(cl.require("input"), first, last);
  make_folder(out_dir);
  aam::Tracker tracker(model, tracker_options(cl));
  const bool stills = cl.has("stills");
  std::ofstream lost((fs::path(out_dir) / "lost.txt").string());
  if (!lost) throw std::runtime_error(out_dir + ": cannot write lost.txt");
  Timings timings;
  int frames = 0, tracked = 0;
  cv::Mat frame;
  std::string name;
  Progress progress(true);
  while (source.next(frame, name)) {
    const aam::TrackResult& r = stills ? tracker.detect_and_fit(frame, aam::PixelLayout::bgr())
                                       : tracker.track(frame, aam::PixelLayout::bgr());
    ++frames;
    timings.add(r);
    if (r.tracked) {
      ++tracked;
      aam::write_landmarks((fs::path(out_dir) / (name + model->scheme->file_extension)).string(), r.landmarks,
                           *model->scheme, frame.cols, frame.rows);
    } else {
      lost << name << "\n";
    }
    progress.update("tracking", frames, source.size());
  }
  progress.finish();
  std::cout << "frames " << frames << ", tracked " << tracked << ", lost " << frames - tracked << "; "
            << timings.summary() << "\n";
  return 0;
}

int cmd_eval(int argc, char** argv) {
  CommandLine cl("eval", "--model FILE --images DIR --annotations DIR [--stills] [options]",
                 "Tracks a folder of images (a sequence in name order, or stills with --stills) and compares\n"
                 "with ground truth: normalised mean error (mean point-to-point distance over the scheme's\n"
                 "normalising distance), and failures: frames with error over 0.1 or no face found. With\n"
                 "--stills, each image is fitted from the detection that belongs to the annotated face (as\n"
                 "300-W evaluations do); images where the detector missed that face count as failures.",
                 {
                     {"model", "FILE", "model with fitting data"},
                     {"images", "DIR", "folder of images"},
                     {"annotations", "DIR", "folder of ground-truth landmark files (default: beside the images)"},
                     {"stills", "", "detect every image afresh instead of tracking"},
                     {"range", "A:B", "only images A to B-1 in name order"},
                     {"threshold", "Q", "fit quality below which the face is lost (default: learnt)"},
                     {"detector", "NAME", "face detector the model is calibrated for (default: the best available)"},
                     {"no-eyelids", "", "keep the cascade's eyelids (do not run the model's eyelid regressions)"},
                     {"csv", "FILE", "write per-frame results (name, tracked, error, quality, ms)"},
                 });
  if (!cl.parse(argc, argv)) return 0;
  cl.reject_positional();
  const auto model = load_tracking_model(cl.require("model"));
  const aam::LandmarkScheme& scheme = *model->scheme;
  const std::string images_dir = cl.require("images");
  aam::DatasetListing listing = aam::list_dataset(images_dir, cl.get("annotations"));
  std::map<std::string, std::string> truth_file;
  for (const auto& a : listing.annotated) truth_file[aam::file_stem(a.image)] = a.annotation;
  if (truth_file.empty()) throw std::runtime_error(images_dir + ": no image has a ground-truth annotation");
  const auto [first, last] = frame_range(cl);
  FrameSource source(images_dir, first, last);
  aam::Tracker tracker(model, tracker_options(cl));
  const bool stills = cl.has("stills");
  std::ofstream csv;
  if (cl.has("csv")) {
    csv.open(cl.get("csv"));
    if (!csv) throw std::runtime_error(cl.get("csv") + ": cannot write");
    csv << "frame,tracked,error,quality,fit_ms,detect_ms\n";
  }
  std::vector<double> errors;
  Timings timings;
  int frames = 0, scored = 0, lost = 0, misses = 0, rejected = 0;
  cv::Mat frame;
  std::string name;
  Progress progress(true);
  while (source.next(frame, name)) {
    ++frames;
    auto it = truth_file.find(name);
    const bool annotated = it != truth_file.end();
    const aam::Shape truth = annotated ? aam::read_landmarks(it->second, scheme, frame.cols, frame.rows) : aam::Shape();
    double error = -1;
    const aam::TrackResult* r = nullptr;
    if (stills) {
      // As in 300-W evaluations: fit the detection that belongs to the
      // annotated face; no such detection is a detector miss.
      const auto t0 = std::chrono::steady_clock::now();
      const auto boxes = tracker.detector().detect(frame, aam::PixelLayout::bgr());
      const double detect_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      timings.detect.push_back(detect_ms);
      const cv::Rect* box = annotated ? aam::box_of_face(boxes, truth) : (boxes.empty() ? nullptr : &boxes[0]);
      if (!box) {
        misses += annotated;
      } else {
        r = &tracker.fit_box(frame, aam::PixelLayout::bgr(), *box);
        timings.fit.push_back(r->fit_ms);
        if (annotated) {
          rejected += !r->tracked;
          error = aam::normalised_error(scheme, aam::shape_in_image(*model, r->state), truth);
        }
      }
    } else {
      r = &tracker.track(frame, aam::PixelLayout::bgr());
      timings.add(*r);
      if (annotated && r->tracked) error = aam::normalised_error(scheme, r->landmarks, truth);
      lost += annotated && !r->tracked;
    }
    if (annotated) {
      ++scored;
      if (error >= 0) errors.push_back(error);
    }
    if (csv) csv << name << "," << (r && r->tracked ? 1 : 0) << "," << error << "," << (r ? r->quality : 0) << ","
                 << (r ? r->fit_ms : 0) << "," << (r ? r->detect_ms : 0) << "\n";
    progress.update("evaluating", frames, source.size());
  }
  progress.finish();
  int failures = lost + misses;
  double sum = 0, max = 0;
  for (double e : errors) failures += e > 0.1, sum += e, max = std::max(max, e);
  std::printf("evaluated %d of %d frames (%s)", scored, frames, stills ? "stills" : "sequence");
  if (stills)
    std::printf("; detector misses %d, fits below the quality threshold %d (scored all the same)\n", misses, rejected);
  else
    std::printf("; no face found in %d\n", lost);
  std::printf("normalised mean error (by %s): mean %.4f, median %.4f, p90 %.4f, max %.4f\n",
              scheme.normalising_name.c_str(), errors.empty() ? 0.0 : sum / errors.size(), aam::percentile(errors, 50),
              aam::percentile(errors, 90), max);
  std::printf("failures (error > 0.1, no face or detector miss): %d of %d (%.1f%%)\n", failures, scored,
              scored ? 100.0 * failures / scored : 0.0);
  std::printf("%s\n", timings.summary().c_str());
  return 0;
}

}  // namespace aamtool
