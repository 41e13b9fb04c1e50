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
#include "aam/photo_enrolment.h"
#include "cli.h"
#include "commands.h"
#include "frames.h"
#include "pictures.h"

namespace fs = std::filesystem;

namespace aamtool {
namespace {

// The shipped models used unless told otherwise (one list for the help and
// the code): the generic model labels the frames, and the person models lend
// their expressions to a photo.
const char* const kGenericModel = "generic-ibug68.aam";
const std::vector<std::string> kExpressionModels = {"cap12-ibug68.aam", "franck-ibug68.aam"};

// "a, b and c".
std::string listed(const std::vector<std::string>& names) {
  std::string text;
  for (size_t i = 0; i < names.size(); ++i)
    text += (i == 0 ? "" : i + 1 == names.size() ? " and " : ", ") + names[i];
  return text;
}

// A shipped model: the file given with --OPTION, or NAME where the shipped
// models are installed, or in the source tree this aamtool was built from.
std::string find_shipped_model(const CommandLine& cl, const std::string& option, const std::string& name) {
  if (cl.has(option)) return cl.get(option);
  std::vector<std::string> dirs;
  const std::string from_environment = aam::model_dir_from_environment();
  if (!from_environment.empty()) dirs.push_back(from_environment);
  dirs.push_back(AAMTOOL_INSTALLED_MODELS_DIR);
  dirs.push_back(AAMTOOL_SOURCE_MODELS_DIR);
  std::string looked;
  for (const auto& d : dirs) {
    const fs::path p = fs::path(d) / name;
    std::error_code ec;
    if (fs::is_regular_file(p, ec)) return p.string();
    looked += " " + d;
  }
  throw std::runtime_error(name + ": not found (looked in" + looked + "); give --" + option + " FILE");
}

std::string find_generic_model(const CommandLine& cl) { return find_shipped_model(cl, "generic", kGenericModel); }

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

double seconds_since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

// The command line, recorded in the model's training information.
std::string command_text(int argc, char** argv) {
  std::string cmd = "aamtool enroll";
  for (int i = 0; i < argc; ++i) cmd += std::string(" ") + argv[i];
  return cmd;
}

// enroll --image PHOTO: a model of the person in one photo, with the
// expression modes of the shipped person models (aam/photo_enrolment.h).
int enroll_photo(const CommandLine& cl, int argc, char** argv, const std::string& photo_path,
                 const std::string& output, const std::string& picture) {
  const auto start = std::chrono::steady_clock::now();
  const double cpu_start = cpu_seconds();
  const int threads = cl.get_int("threads", 0, 0, 256);
  aam::PhotoRenderingOptions rendering;
  rendering.count = cl.get_int("renderings", rendering.count, 12, 2000);
  std::vector<std::string> expression_paths = cl.get_all("expression-model");
  if (expression_paths.empty())
    for (const std::string& name : kExpressionModels)
      expression_paths.push_back(find_shipped_model(cl, "expression-model", name));
  const cv::Mat photo = cv::imread(photo_path, cv::IMREAD_COLOR);
  if (photo.empty()) throw std::runtime_error(photo_path + ": cannot read the photo");
  // enroll --image me.png --output me.aam would write its picture, me.png,
  // over the photo.
  for (const std::string& written : {output, picture}) {
    std::error_code ec;
    if (fs::equivalent(photo_path, written, ec))
      throw UsageError(written + " is the photo itself; give another " +
                       (written == output ? std::string("--output") : std::string("--picture FILE")));
  }
  check_writable(output);
  check_writable(picture);

  const std::string generic_path = find_generic_model(cl);
  const auto generic = std::make_shared<const aam::Model>(aam::load_model(generic_path));
  if (!generic->fitting) throw std::runtime_error(generic_path + ": the model has no fitting data, it cannot fit");
  std::vector<std::shared_ptr<const aam::Model>> people;
  for (const auto& path : expression_paths) {
    auto m = std::make_shared<const aam::Model>(aam::load_model(path));
    std::string why;
    if (!aam::compatible(*generic, *m, &why))
      throw std::runtime_error(path + ": does not pair with " + generic_path + " (" + why + ")");
    people.push_back(std::move(m));
  }

  const aam::PhotoFace face = aam::fit_photo(generic, photo);
  if (!face.found) {
    char detail[96];
    if (face.landmarks.size() == 0)
      std::snprintf(detail, sizeof detail, "the detector found no face");
    else
      std::snprintf(detail, sizeof detail, "the best fit has quality %.3f, under the %.3f needed", face.quality,
                    face.threshold);
    throw std::runtime_error(photo_path + ": no usable face (" + detail +
                             "); a photo of one face, frontal or turned a little, at least 100 pixels across");
  }
  const aam::ExpressionSpace space = aam::pooled_expression_space(people);
  const std::vector<aam::LabelledImage> pictures =
      aam::expression_renderings(*generic, space, photo, face.landmarks, rendering);

  aam::ModelTrainingOptions options = aam::photo_training_options(*generic);
  options.appearance.threads = threads;
  options.fitter.threads = threads;
  options.appearance.command = command_text(argc, argv);
  aam::TrainedModel trained = [&] {
    ScratchFolder scratch;
    return aam::train_model(*generic->scheme, pictures, options, scratch.path());
  }();
  const auto model = std::make_shared<const aam::Model>(std::move(trained.model));
  std::string why;
  if (!aam::compatible(*generic, *model, &why))
    throw std::logic_error("the enrolled model does not pair with " + generic_path + ": " + why);
  // The new model on the photo itself, against the generic model's fit.
  const aam::ValidationResult v = aam::validate_model(model, {{photo, face.landmarks}});
  aam::save_model(*model, output);
  write_image(picture, model_overview(*model, 6,
                                      fs::path(output).filename().string() + ": mean and first appearance modes"));

  std::cout << std::fixed << std::setprecision(1);
  std::cout << "enrolled " << fs::path(output).filename().string() << " from the photo " << photo_path << " in "
            << seconds_since(start) << " s (" << cpu_seconds() - cpu_start << " s of processor time)\n"
            << std::setprecision(3) << "  face:         fitted by the generic model, quality " << face.quality
            << " (needs " << face.threshold << ")\n"
            << "  expressions:  " << space.modes() << " modes pooled from " << people.size()
            << " person models, " << std::setprecision(1)
            << 100 * space.variances.sum() / space.total_variance << " % of their variation; " << pictures.size()
            << " renderings\n"
            << "  modes:        " << model->shape.modes() << " shape, " << model->texture.modes() << " texture, "
            << model->combined.modes() << " appearance\n";
  if (v.fitted)
    std::cout << std::setprecision(4) << "  validation:   the new model fits the photo with normalised error "
              << v.mean_error << " against the generic model's fit\n";
  else
    std::cout << "  validation:   the new model does not find the face in the photo\n";
  std::cout << "  reference frame: " << model->reference_frame.id_string() << " (that of " << generic_path << ")\n"
            << "  wrote " << output << " and " << picture << "\n";
  return 0;
}

}  // namespace

int cmd_enroll(int argc, char** argv) {
  const aam::EnrolmentOptions defaults;
  CommandLine cl(
      "enroll", "(--video CLIP | --images DIR | --image PHOTO) --output NAME.aam [options]",
      "Makes a model of one person from a plain video of them (or a folder of photos), to use as a\n"
      "target (or a source) beside the shipped models: no landmark files needed. The shipped generic\n"
      "model labels the frames; frames it cannot vouch for are dropped; of the rest, frames that differ\n"
      "in expression, pose and look are kept and near-duplicates dropped; the model is trained on them\n"
      "in the generic model's reference frame, with the options of the shipped person models. Every\n"
      "10th kept frame is held back and the new model's fitting error on it is reported. Also writes\n"
      "NAME.png, a picture of the model's mean and first appearance modes.\n\n"
      "With --image, a model of the person in one photo: the face is fitted by the generic model, and\n"
      "the expressions of the shipped person models (how their shapes and textures change) are moved\n"
      "onto it and rendered into the photo, to train on. Use it as a target, or with\n"
      "mode=expression-transfer and the photo as target-scene.",
      {
          {"video", "CLIP", "video of the person (any format OpenCV reads)"},
          {"images", "DIR", "folder of photos of the person instead (each detected afresh)"},
          {"image", "PHOTO", "one photo of the person instead: a model with borrowed expressions"},
          {"output", "FILE", "model file to write"},
          {"picture", "FILE", "where to write the picture of the model (default: the output with .png)"},
          {"generic", "FILE", std::string("the model that labels the frames (default: the shipped ") + kGenericModel + ")"},
          {"range", "A:B", "only frames A to B-1 (decode order or name order)"},
          {"max-frames", "N",
           "choose at most N frames, a tenth of them held back (default " + std::to_string(defaults.max_frames) + ")"},
          {"min-separation", "D",
           "frames nearer than D (in the generic model's standard deviations) are near-duplicates (default " +
               number_text(defaults.min_separation) + ")"},
          {"validation-every", "K",
           "hold back every K-th kept frame to measure the model (default " +
               std::to_string(defaults.validation_every) + "; 0: none)"},
          {"renderings", "N",
           "with --image: expressions rendered to train on (default " + std::to_string(aam::PhotoRenderingOptions{}.count) +
               ")"},
          {"expression-model", "FILE",
           "with --image: a person model whose expressions are borrowed, repeatable (default: the shipped " +
               listed(kExpressionModels) + ")",
           true},
          {"threads", "N", "threads for training (default: one per core)"},
          {"quiet", "", "print only the summary"},
      });
  if (!cl.parse(argc, argv)) return 0;
  cl.reject_positional();
  if (cl.has("video") + cl.has("images") + cl.has("image") != 1)
    throw UsageError("give --video CLIP, --images DIR or --image PHOTO (one of them)");
  const std::string output = cl.require("output");
  const std::string picture =
      cl.has("picture") ? cl.get("picture") : fs::path(output).replace_extension(".png").string();
  if (cl.has("image")) {
    for (const char* clip_only : {"range", "max-frames", "min-separation", "validation-every"})
      if (cl.has(clip_only)) throw UsageError(std::string("--") + clip_only + " is for --video and --images");
    return enroll_photo(cl, argc, argv, cl.get("image"), output, picture);
  }
  for (const char* photo_only : {"renderings", "expression-model"})
    if (cl.has(photo_only)) throw UsageError(std::string("--") + photo_only + " is for --image");
  const bool stills = cl.has("images");
  const std::string input = stills ? cl.get("images") : cl.get("video");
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
  training_options.appearance.command = command_text(argc, argv);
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
  for (const auto& d : model->fitting->calibrations)
    std::cout << "  detector:     " << d.detector << " found the face in " << d.calibration_images << " of "
              << d.training_images << " frames\n";
  std::cout << "  reference frame: " << model->reference_frame.id_string() << " (that of " << generic_path << ")\n"
            << "  wrote " << output << " and " << picture << "\n";
  return 0;
}

}  // namespace aamtool
