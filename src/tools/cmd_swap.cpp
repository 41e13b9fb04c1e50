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
#include "aam/model_io.h"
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

}  // namespace

int cmd_swap(int argc, char** argv) {
  CommandLine cl(
      "swap", "--source-model S --target-model T --input PATH --output PATH [options]",
      "Tracks the face in the input with the source model, transfers its expression onto the target\n"
      "model and composites the result: face swap (the target's face on the tracked head) or, with\n"
      "--scene, expression transfer onto a still image of the target. Input and output are video\n"
      "files or folders of images; every frame is written, unchanged when no face is tracked.",
      {
          {"source-model", "FILE", "model that tracks the person in the input"},
          {"target-model", "FILE", "model of the identity to render (same scheme and frame)"},
          {"input", "PATH", "video file or folder of images"},
          {"output", "PATH", "video file (.mp4, .avi, .mkv, .webm) or folder for PNG frames"},
          {"alpha", "A", "transfer weight from 0 (projection) to 1 (direct), default 0.6"},
          {"scene", "IMAGE", "expression transfer onto this still image of the target"},
          {"mode", "MODE", "face-swap (default), expression-transfer (needs --scene) or track"},
          {"weights", "FILE", "placement weight per landmark (numbers, one per landmark)"},
          {"no-color", "", "do not match the face's colours to the skin underneath"},
          {"feather", "F", "mask edge softness as a fraction of the face width (default 0.04)"},
          {"smoothing", "S", "temporal smoothing of the placement, 0 to 0.95 (default 0.3)"},
          {"range", "A:B", "only frames A to B-1"},
          {"identity-frames", "N", "learn the source person's average over a track's first N frames and\n"
                                   "                            transfer only the expression (default 100; 0: everything)"},
      });
  if (!cl.parse(argc, argv)) return 0;
  cl.reject_positional();
  aam::SwapOptions options;
  options.alpha = cl.get_double("alpha", 0.6, 0, 1);
  options.compositor.colour_transfer = !cl.has("no-color");
  options.compositor.feather = cl.get_double("feather", options.compositor.feather, 0, 0.5);
  options.compositor.placement_smoothing =
      cl.get_double("smoothing", options.compositor.placement_smoothing, 0, 0.95);
  options.identity_frames = cl.get_int("identity-frames", options.identity_frames, 0, 1000000);
  options.mode = cl.has("mode") ? parse_mode(cl.get("mode"))
                                : (cl.has("scene") ? aam::SwapMode::ExpressionTransfer : aam::SwapMode::FaceSwap);
  if (options.mode == aam::SwapMode::ExpressionTransfer && !cl.has("scene"))
    throw UsageError("expression-transfer needs --scene IMAGE");
  if (cl.has("weights")) options.weights = read_weights(cl.get("weights"));
  const auto source = std::make_shared<const aam::Model>(aam::load_model(cl.require("source-model")));
  const auto target = std::make_shared<const aam::Model>(aam::load_model(cl.require("target-model")));
  if (!source->fitting) throw std::runtime_error(cl.get("source-model") + ": the source model has no fitting data");
  const auto [first, last] = frame_range(cl);
  FrameSource input(cl.require("input"), first, last);
  FrameSink output(cl.require("output"), input.fps());
  aam::FaceSwapper swapper(source, target, options);
  if (cl.has("scene")) {
    const cv::Mat scene = cv::imread(cl.get("scene"), cv::IMREAD_COLOR);
    if (scene.empty()) throw std::runtime_error(cl.get("scene") + ": cannot read the scene image");
    try {
      swapper.set_scene(scene);
    } catch (const std::runtime_error& e) {
      throw std::runtime_error(cl.get("scene") + ": " + e.what());
    }
  }
  cv::Mat frame;
  std::string name;
  int frames = 0, swapped = 0;
  std::vector<double> track_ms, transfer_ms, composite_ms;
  Progress progress(true);
  while (input.next(frame, name)) {
    const aam::TrackResult& r = swapper.process(frame, aam::PixelLayout::bgr());
    ++frames;
    if (r.tracked) {
      ++swapped;
      const auto& t = swapper.timings();
      track_ms.push_back(t.track_ms);
      transfer_ms.push_back(t.transfer_ms);
      composite_ms.push_back(t.composite.placement_ms + t.composite.colour_ms + t.composite.render_ms);
    }
    output.write(frame, name);
    progress.update("swapping", frames, input.size());
  }
  progress.finish();
  std::printf("frames %d, with a face %d, passed unchanged %d; median ms: tracking %.2f, transfer %.2f, "
              "placement+colour+compositing %.2f\n",
              frames, swapped, frames - swapped, aam::percentile(track_ms, 50), aam::percentile(transfer_ms, 50),
              aam::percentile(composite_ms, 50));
  return 0;
}

}  // namespace aamtool
