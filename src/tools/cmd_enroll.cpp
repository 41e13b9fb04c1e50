// aamtool enroll: a person-specific target model from a plain video or a
// folder of photos of one person (aam/enrolment.h does the work).
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>

#include "aam/enrolment.h"
#include "aam/model_io.h"
#include "cli.h"
#include "commands.h"
#include "frames.h"
#include "pictures.h"

namespace fs = std::filesystem;

namespace aamtool {
namespace {

// The generic model: --generic, or the shipped one where it is installed,
// or in the source tree this aamtool was built from.
std::string find_generic_model(const CommandLine& cl) {
  if (cl.has("generic")) return cl.get("generic");
  const char* env = std::getenv("AAM_MODELS_DIR");
  std::vector<std::string> dirs;
  if (env && *env) dirs.push_back(env);
  dirs.push_back(AAMTOOL_INSTALLED_MODELS_DIR);
  dirs.push_back(AAMTOOL_SOURCE_MODELS_DIR);
  std::string looked;
  for (const auto& d : dirs) {
    const fs::path p = fs::path(d) / "generic-ibug68.aam";
    std::error_code ec;
    if (fs::is_regular_file(p, ec)) return p.string();
    looked += " " + d;
  }
  throw std::runtime_error("generic-ibug68.aam: not found (looked in" + looked + "); give --generic FILE");
}

// Fails early, before minutes of work, if `path` cannot be written: opens it
// for appending (which leaves an existing file as it is) and removes it
// again if it was not there.
void check_writable(const std::string& path) {
  const fs::path p(path);
  const fs::path dir = p.has_parent_path() ? p.parent_path() : fs::path(".");
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw std::runtime_error(path + ": cannot write (no folder " + dir.string() + ")");
  if (fs::is_directory(p, ec)) throw std::runtime_error(path + ": cannot write (it is a folder)");
  const bool existed = fs::exists(p, ec);
  if (!std::ofstream(path, std::ios::app)) throw std::runtime_error(path + ": cannot write");
  if (!existed) fs::remove(p, ec);
}

// A scratch folder for the training pictures, removed with it.
class ScratchFolder {
 public:
  ScratchFolder() {
    std::string pattern = (fs::temp_directory_path() / "aamtool-enroll-XXXXXX").string();
    if (!::mkdtemp(pattern.data())) throw std::runtime_error(pattern + ": cannot create a scratch folder");
    path_ = pattern;
  }
  ~ScratchFolder() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  ScratchFolder(const ScratchFolder&) = delete;
  ScratchFolder& operator=(const ScratchFolder&) = delete;
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

double cpu_seconds() { return static_cast<double>(std::clock()) / CLOCKS_PER_SEC; }

}  // namespace

int cmd_enroll(int argc, char** argv) {
  const aam::EnrolmentOptions defaults;
  CommandLine cl(
      "enroll", "(--video CLIP | --images DIR) --output NAME.aam [options]",
      "Makes a model of one person from a plain video of them (or a folder of photos), to use as a\n"
      "target (or a source) beside the shipped models: no landmark files needed. The shipped generic\n"
      "model labels the frames; frames it cannot vouch for are dropped; of the rest, frames that differ\n"
      "in expression, pose and look are kept and near-duplicates dropped; the model is trained on them\n"
      "in the generic model's reference frame, with the options of the shipped person models. Every\n"
      "10th kept frame is held back and the new model's fitting error on it is reported. Also writes\n"
      "NAME.png, a picture of the model's mean and first appearance modes.",
      {
          {"video", "CLIP", "video of the person (any format OpenCV reads)"},
          {"images", "DIR", "folder of photos of the person instead (each detected afresh)"},
          {"output", "FILE", "model file to write"},
          {"picture", "FILE", "where to write the picture of the model (default: the output with .png)"},
          {"generic", "FILE", "the model that labels the frames (default: the shipped generic-ibug68.aam)"},
          {"range", "A:B", "only frames A to B-1 (decode order or name order)"},
          {"max-frames", "N",
           "choose at most N frames, a tenth of them held back (default " + std::to_string(defaults.max_frames) + ")"},
          {"min-separation", "D",
           "frames nearer than D (in the generic model's standard deviations) are near-duplicates (default " +
               number_text(defaults.min_separation) + ")"},
          {"validation-every", "K",
           "hold back every K-th kept frame to measure the model (default " +
               std::to_string(defaults.validation_every) + "; 0: none)"},
          {"threads", "N", "threads for training (default: one per core)"},
          {"quiet", "", "print only the summary"},
      });
  if (!cl.parse(argc, argv)) return 0;
  cl.reject_positional();
  if (cl.has("video") == cl.has("images")) throw UsageError("give --video CLIP or --images DIR (one of them)");
  const bool stills = cl.has("images");
  const std::string input = stills ? cl.get("images") : cl.get("video");
  const std::string output = cl.require("output");
  const std::string picture =
      cl.has("picture") ? cl.get("picture") : fs::path(output).replace_extension(".png").string();
  aam::EnrolmentOptions options;
  options.max_frames = cl.get_int("max-frames", options.max_frames, 4, 100000);
  options.min_separation = cl.get_double("min-separation", options.min_separation, 0, 100);
  options.validation_every = cl.get_int("validation-every", options.validation_every, 0, 1000);
  if (options.validation_every == 1) throw UsageError("--validation-every must be 0 (none) or at least 2");
  const int threads = cl.get_int("threads", 0, 0, 256);
  const bool quiet = cl.has("quiet");
  const auto [first, last] = frame_range(cl);
  {
    std::error_code ec;
    if (!fs::exists(input, ec)) throw std::runtime_error(input + ": no such file or folder");
    if (stills && !fs::is_directory(input, ec)) throw std::runtime_error(input + ": not a folder (--images)");
    if (!stills && fs::is_directory(input, ec)) throw std::runtime_error(input + ": a folder; use --images for photos");
  }
  check_writable(output);
  check_writable(picture);

  const auto start = std::chrono::steady_clock::now();
  const double cpu_start = cpu_seconds();
  auto seconds_since = [](std::chrono::steady_clock::time_point t) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
  };
  const std::string generic_path = find_generic_model(cl);
  const auto generic = std::make_shared<const aam::Model>(aam::load_model(generic_path));
  if (!generic->fitting) throw std::runtime_error(generic_path + ": the model has no fitting data, it cannot label");

  // 1. Label every frame; keep the fits the tracker vouches for.
  Progress progress(!quiet);
  aam::EnrolmentLabeller labeller(generic, stills, options.summary);
  {
    FrameSource source(input, first, last);
    cv::Mat frame;
    std::string name;
    try {
      while (source.next(frame, name)) {
        labeller.add(frame);
        progress.update("labelling frames", labeller.frames(), source.size());
      }
    } catch (const std::runtime_error& e) {
      if (labeller.frames() == 0) throw std::runtime_error(input + ": " + e.what());
      throw;
    }
  }
  progress.finish();
  const double label_seconds = seconds_since(start);
  const auto& kept = labeller.kept();
  if (!quiet)
    std::cerr << "labelled " << labeller.frames() << " frames in " << std::fixed << std::setprecision(1)
              << label_seconds << " s: face tracked in " << labeller.tracked() << ", vouched for in " << kept.size()
              << "\n";
  // Fewer frames cannot give a shape model, its choice of modes by
  // validation (every fifth frame held out) and a texture model worth having.
  const int min_frames = 8;
  if (kept.empty())
    throw std::runtime_error(input + ": no face found that the generic model could vouch for, in " +
                             std::to_string(labeller.frames()) + " frame(s)");
  if (static_cast<int>(kept.size()) < min_frames)
    throw std::runtime_error(input + ": only " + std::to_string(kept.size()) +
                             " frame(s) with a face vouched for, of " +
                             std::to_string(labeller.frames()) + "; enrolment needs at least " +
                             std::to_string(min_frames));

  // 2. Select frames that differ; drop near-duplicates.
  std::vector<Eigen::VectorXd> summaries;
  for (const auto& f : kept) summaries.push_back(f.summary);
  double separation = 0;
  std::vector<int> chosen = aam::select_diverse(summaries, options.max_frames, options.min_separation, &separation);
  if (!quiet)
    std::cerr << "chose " << chosen.size() << " distinct frames of the " << kept.size() << ", each at least "
              << std::setprecision(2) << separation << " from the others\n";
  std::sort(chosen.begin(), chosen.end());  // input order, for reading them again and for the hold-back
  if (static_cast<int>(chosen.size()) < min_frames)
    throw std::runtime_error(input + ": only " + std::to_string(chosen.size()) +
                             " distinct frame(s); enrolment needs at least " + std::to_string(min_frames) +
                             " (a clip with more movement, or a smaller --min-separation)");

  // 3. Read the chosen frames again (only they are held in memory).
  const std::vector<bool> held = aam::held_back(static_cast<int>(chosen.size()), options.validation_every);
  std::vector<aam::LabelledImage> training, validation;
  {
    FrameSource source(input, first, last);
    cv::Mat frame;
    std::string name;
    size_t next = 0;
    for (int index = 0; next < chosen.size() && source.next(frame, name); ++index) {
      const aam::LabelledFrame& f = kept[chosen[next]];
      if (index != f.index) continue;
      (held[next] ? validation : training).push_back({frame.clone(), f.landmarks});
      ++next;
      progress.update("reading chosen frames", static_cast<int>(next), static_cast<int>(chosen.size()));
    }
    if (next != chosen.size()) throw std::runtime_error(input + ": gave fewer frames on a second reading");
  }
  progress.finish();

  // 4. Train in the generic model's reference frame.
  aam::ModelTrainingOptions training_options = aam::person_training_options(*generic);
  training_options.appearance.threads = threads;
  training_options.fitter.threads = threads;
  training_options.appearance.progress = [&](const std::string& stage, int done, int total) {
    progress.update(stage, done, total);
  };
  {
    std::string cmd = "aamtool enroll";
    for (int i = 0; i < argc; ++i) cmd += std::string(" ") + argv[i];
    training_options.appearance.command = cmd;
  }
  const auto train_start = std::chrono::steady_clock::now();
  aam::TrainedModel trained = [&] {
    ScratchFolder scratch;
    return aam::train_model(*generic->scheme, training, training_options, scratch.path());
  }();
  progress.finish();
  const double train_seconds = seconds_since(train_start);
  const auto model = std::make_shared<const aam::Model>(std::move(trained.model));

  // 5. Validate on the frames held back.
  const aam::ValidationResult v = aam::validate_model(model, validation);
  std::string why;
  if (!aam::compatible(*generic, *model, &why))
    throw std::logic_error("the enrolled model does not pair with " + generic_path + ": " + why);
  aam::save_model(*model, output);

  write_image(picture, model_overview(*model, 6,
                                      fs::path(output).filename().string() + ": mean and first appearance modes"));
  const double total_seconds = seconds_since(start);
  const double cpu_total = cpu_seconds() - cpu_start;

  std::cout << std::fixed << std::setprecision(1);
  std::cout << "enrolled " << fs::path(output).filename().string() << " from " << input << " in " << total_seconds
            << " s (" << cpu_total << " s of processor time; labelling " << label_seconds << " s, training "
            << train_seconds << " s)\n"
            << "  frames read:  " << labeller.frames() << " (face tracked in " << labeller.tracked()
            << ", vouched for in " << kept.size() << ")\n"
            << "  frames used:  " << training.size() << " for training, " << validation.size()
            << " held back for validation (" << chosen.size() << " chosen as distinct, " << std::setprecision(2)
            << separation << std::setprecision(1) << " apart)\n"
            << "  modes:        " << model->shape.modes() << " shape, " << model->texture.modes() << " texture, "
            << model->combined.modes() << " appearance\n";
  std::cout << std::setprecision(4);
  if (v.pictures > 0)
    std::cout << "  validation:   normalised mean error " << v.mean_error << " (median " << v.median_error
              << ") against the generic model's labels, fitted in " << v.fitted << " of " << v.pictures
              << " held-back frames\n";
  else
    std::cout << "  validation:   none ("
              << (options.validation_every == 0 ? "--validation-every 0" : "too few frames to hold any back") << ")\n";
  for (const auto& d : model->fitting->detectors)
    std::cout << "  detector:     " << d.detector << " found the face in " << d.calibration_images << " of "
              << d.training_images << " frames\n";
  std::cout << "  reference frame: " << model->frame.id_string() << " (that of " << generic_path << ")\n"
            << "  wrote " << output << " and " << picture << "\n";
  return 0;
}

}  // namespace aamtool
