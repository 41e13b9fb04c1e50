// aamtool swap: face swap or expression transfer over a video or a folder of
// images, for tests and figures.
#include <cctype>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>
#include <sstream>

#include "aam/face_swap.h"
#include "aam/swap_setup.h"
#include "aam/statistics.h"
#include "cli.h"
#include "commands.h"
#include "frames.h"

namespace fs = std::filesystem;

namespace aamtool {
namespace {

std::vector<double> read_weights(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot read the weights file");
  std::vector<double> w;
  for (std::string line; std::getline(in, line);) {
    const auto hash = line.find('#');
    if (hash != std::string::npos) line.erase(hash);
    for (char& c : line)
      if (c == ',' || c == ';') c = ' ';
    std::istringstream fields(line);
    for (std::string tok; fields >> tok;) {
      char* end = nullptr;
      const double v = std::strtod(tok.c_str(), &end);
      if (*end != '\0') throw std::runtime_error(path + ": '" + tok + "' is not a number");
      w.push_back(v);
    }
  }
  return w;
}

std::string lower_extension(const std::string& path) {
  std::string ext = fs::path(path).extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return ext;
}

// Frames out: a video file (by extension) or a folder of PNG images.
class FrameSink {
 public:
  FrameSink(const std::string& path, double fps) : path_(path) {
    const std::string ext = lower_extension(path);
    const std::map<std::string, std::string> fourcc = {
        {".mp4", "mp4v"}, {".mov", "mp4v"}, {".avi", "MJPG"}, {".mkv", "mp4v"}, {".webm", "VP80"}};
    auto it = fourcc.find(ext);
    if (it != fourcc.end()) {
      is_video_ = true;
      fourcc_ = cv::VideoWriter::fourcc(it->second[0], it->second[1], it->second[2], it->second[3]);
      fps_ = fps;
      return;
    }
    std::error_code ec;
    if (!ext.empty() && !fs::is_directory(path, ec))
      throw UsageError("--output must be a video (.mp4, .avi, .mkv, .webm, .mov) or a folder");
    make_folder(path);
  }
  void write(const cv::Mat& frame, const std::string& name) {
    if (!is_video_) {
      const std::string file = (fs::path(path_) / (name + ".png")).string();
      write_image(file, frame);
      return;
    }
    if (!writer_.isOpened()) {
      if (!writer_.open(path_, fourcc_, fps_, frame.size()))
        throw std::runtime_error(path_ + ": cannot write this kind of video here (try .avi or a folder)");
    }
    writer_.write(frame);
  }

 private:
  std::string path_;
  bool is_video_ = false;
  int fourcc_ = 0;
  double fps_ = 25;
  cv::VideoWriter writer_;
};

aam::SwapMode parse_mode(const std::string& m) {
  if (m == "face-swap") return aam::SwapMode::FaceSwap;
  if (m == "expression-transfer") return aam::SwapMode::ExpressionTransfer;
  if (m == "track") return aam::SwapMode::Track;
  throw UsageError("--mode must be face-swap, expression-transfer or track (got '" + m + "')");
}

// One line per face and frame, for applications and benchmarks.
class FaceReportFile {
 public:
  explicit FaceReportFile(const std::string& path) {
    if (path.empty()) return;
    out_.open(path);
    if (!out_) throw std::runtime_error(path + ": cannot write the report");
    out_ << "frame,id,outcome,tracked,vouched,quality,x,y,width,height,target\n";
  }
  void write(const std::string& frame, const std::vector<aam::FaceReport>& faces) {
    if (!out_.is_open()) return;
    for (const aam::FaceReport& f : faces)
      out_ << frame << ',' << f.id << ',' << aam::outcome_name(f.outcome) << ',' << f.tracked << ',' << f.vouched
           << ',' << f.quality << ',' << f.region.x << ',' << f.region.y << ',' << f.region.width << ','
           << f.region.height << ',' << f.target << '\n';
  }

 private:
  std::ofstream out_;
};

}  // namespace

int cmd_swap(int argc, char** argv) {
  const aam::SwapOptions defaults;
  CommandLine cl(
      "swap", "--source-model S --target-model T [--target-model T2 ...] --input PATH --output PATH [options]",
      "Tracks every face in the input with the source model, transfers each one's expression onto a\n"
      "target model and composites the result: face swap (a target's face on each tracked head) or,\n"
      "with --scene, expression transfer onto a still image of the target. Several target models are\n"
      "given to tracks in turn. Input and output are video files or folders of images (a folder of\n"
      "unrelated photos, of any sizes, with --stills); every frame is written, unchanged where no face\n"
      "is tracked (or with the faces that are not swapped hidden, with --conceal).",
      {
          {"source-model", "FILE", "model that tracks the people in the input"},
          {"target-model", "FILE", "model of an identity to render (same scheme and frame); repeatable", true},
          {"input", "PATH", "video file or folder of images"},
          {"output", "PATH", "video file (.mp4, .avi, .mkv, .webm) or folder for PNG frames"},
          {"stills", "", "the input's images are unrelated photos: each is searched afresh (its faces fitted from more starts)"},
          {"no-eyelids", "", "keep the tracker's cascade eyelids (do not run the source model's eyelid regressions)"},
          {"no-eye-textures", "", "draw the target's eyes with the transferred texture only (not its own texture\n"
                                  "at the drawn opening)"},
          {"alpha", "A", "transfer weight from 0 (projection) to 1 (direct), default " + number_text(defaults.alpha)},
          {"scene", "IMAGE", "expression transfer onto this still image of the (first) target"},
          {"mode", "MODE", "face-swap (default), expression-transfer (needs --scene) or track"},
          {"max-faces", "N", "faces tracked and swapped at once (default " + std::to_string(defaults.max_faces) + ")"},
          {"conceal", "HOW", "none (default), blur or pixelate: hide every face that is not swapped,\n"
                             "and the head around every face that is"},
          {"no-conceal-surroundings", "", "with --conceal, leave the head around a swapped face as it is"},
          {"linger", "N", "frames a lost face stays concealed where it was (default " +
                              std::to_string(defaults.linger_frames) + ")"},
          {"weights", "FILE", "placement weight per landmark (numbers, one per landmark)"},
          {"no-color", "", "do not match the face's colours to the skin underneath"},
          {"feather", "F", "mask edge softness as a fraction of the face width (default " +
                               number_text(defaults.compositor.feather) + ")"},
          {"smoothing", "S", "temporal smoothing of the placement, 0 to 0.95 (default " +
                                 number_text(defaults.compositor.placement_smoothing) + ")"},
          {"range", "A:B", "only frames A to B-1"},
          {"identity-frames", "N", "learn each source person's neutral face (the median) over a track's\n"
                                   "first N frames and transfer only the expression (default " +
                                       std::to_string(defaults.identity_frames) + "; 0: everything)"},
          {"report", "FILE", "write a line per face and frame (id, outcome, quality, region, target) as CSV"},
      });
  if (!cl.parse(argc, argv)) return 0;
  cl.reject_positional();
  aam::SwapOptions options;
  options.alpha = cl.get_double("alpha", defaults.alpha, 0, 1);
  options.compositor.colour_transfer = !cl.has("no-color");
  options.compositor.feather = cl.get_double("feather", options.compositor.feather, 0, 0.5);
  options.compositor.placement_smoothing =
      cl.get_double("smoothing", options.compositor.placement_smoothing, 0, 0.95);
  options.identity_frames = cl.get_int("identity-frames", options.identity_frames, 0, 1000000);
  options.max_faces = cl.get_int("max-faces", options.max_faces, 1, 64);
  options.linger_frames = cl.get_int("linger", options.linger_frames, 0, 100000);
  try {
    options.conceal = aam::conceal_mode_of(cl.get("conceal", "none"));
    options.conceal_surroundings = !cl.has("no-conceal-surroundings");
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("--") + e.what());
  }
  options.mode = cl.has("mode") ? parse_mode(cl.get("mode"))
                                : (cl.has("scene") ? aam::SwapMode::ExpressionTransfer : aam::SwapMode::FaceSwap);
  if (options.mode == aam::SwapMode::ExpressionTransfer && !cl.has("scene"))
    throw UsageError("expression-transfer needs --scene IMAGE");
  if (cl.has("weights")) options.weights = read_weights(cl.get("weights"));
  // Offline, detection runs on this thread: the same output every run.
  options.background_detection = false;
  aam::SwapFiles files;
  files.source_model = cl.require("source-model");
  files.target_models = cl.get_all("target-model");
  if (files.target_models.empty()) throw UsageError("--target-model is required");
  files.target_scene = cl.get("scene");
  const bool stills = cl.has("stills");
  if (stills) options = aam::still_photo_options(options);
  options.tracker.refine_eyelids = !cl.has("no-eyelids");
  options.eye_textures = !cl.has("no-eye-textures");
  const auto [first, last] = frame_range(cl);
  aam::ModelCache models;
  std::vector<aam::SwapSetupError> warnings;
  const std::unique_ptr<aam::FaceSwapper> swapper = aam::build_face_swapper(files, options, models, &warnings);
  for (const auto& w : warnings) std::fprintf(stderr, "warning: %s\n", w.what());
  FrameSource input(cl.require("input"), first, last);
  FrameSink output(cl.require("output"), input.fps());
  FaceReportFile report(cl.get("report"));
  cv::Mat frame;
  cv::Size last_size;
  std::string name;
  int frames = 0, with_face = 0, faces_swapped = 0, faces_concealed = 0;
  std::vector<double> track_ms, transfer_ms, composite_ms;
  Progress progress(true);
  while (input.next(frame, name)) {
    // A photo of another size (or any photo, with --stills) is another scene.
    if (stills || frame.size() != last_size) swapper->reset();
    last_size = frame.size();
    const std::vector<aam::FaceReport>& faces = swapper->process(frame, aam::PixelLayout::bgr());
    ++frames;
    const aam::SwapTimings& t = swapper->timings();
    if (t.swapped > 0) {
      ++with_face;
      track_ms.push_back(t.track_ms);
      transfer_ms.push_back(t.transfer_ms);
      composite_ms.push_back(t.composite.total());
    }
    for (const aam::FaceReport& f : faces) {
      faces_swapped += f.outcome == aam::FaceOutcome::Swapped;
      faces_concealed += f.outcome == aam::FaceOutcome::Concealed;
    }
    report.write(name, faces);
    output.write(frame, name);
    progress.update("swapping", frames, input.size());
  }
  progress.finish();
  std::printf("frames %d, with a face swapped %d, passed unchanged %d; faces swapped %d, concealed %d; "
              "median ms: tracking %.2f, transfer %.2f, placement+colour+compositing %.2f\n",
              frames, with_face, frames - with_face, faces_swapped, faces_concealed, aam::percentile(track_ms, 50),
              aam::percentile(transfer_ms, 50), aam::percentile(composite_ms, 50));
  return 0;
}

}  // namespace aamtool
