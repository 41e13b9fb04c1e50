// aamtool train: build a model from annotated images.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <opencv2/imgcodecs.hpp>
#include <set>
#include <sstream>

#include "aam/dataset.h"
#include "aam/fitter_training.h"
#include "aam/landmark_io.h"
#include "aam/model_builder.h"
#include "aam/model_io.h"
#include "aam/training_pipeline.h"
#include "cli.h"
#include "commands.h"
#include "frames.h"

namespace aamtool {
namespace {

aam::ModeSelection mode_selection(const CommandLine& cl, const std::string& count_opt, const std::string& fraction_opt,
                                  double default_fraction) {
  if (cl.has(count_opt) && cl.has(fraction_opt))
    throw UsageError("give --" + count_opt + " or --" + fraction_opt + ", not both");
  if (cl.has(count_opt)) return aam::ModeSelection::count(cl.get_int(count_opt, 0, 1, 10000));
  return aam::ModeSelection::fraction(cl.get_double(fraction_opt, default_fraction, 0.01, 1.0));
}

std::set<std::string> read_stem_list(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot read the image list");
  std::set<std::string> stems;
  for (std::string line; std::getline(in, line);) {
    while (!line.empty() && (line.back() == '\r' || line.back() == ' ')) line.pop_back();
    if (!line.empty() && line[0] != '#') stems.insert(aam::file_stem(line));
  }
  return stems;
}

// "24,32,40": a list of numbers as --stages takes it.
std::string number_list_text(const std::vector<double>& values) {
  std::string text;
  for (double v : values) text += (text.empty() ? "" : ",") + number_text(v);
  return text;
}

std::string percent(double f) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "%.1f%%", 100 * f);
  return buf;
}

}  // namespace

int cmd_train(int argc, char** argv) {
  // The defaults the help states are those the training uses.
  const aam::ModelTrainingOptions defaults;
  const aam::TrainingOptions& appearance_defaults = defaults.appearance;
  const aam::FitterTrainingOptions& fitting_defaults = defaults.fitter;
  CommandLine cl(
      "train", "--scheme SCHEME --images DIR --output FILE [options]",
      "Trains an Active Appearance Model (shape, texture and combined PCA) from annotated images.\n"
      "Annotations are matched to images by file stem (.pts or .asf), in --annotations DIR or\n"
      "beside the images; images without one are reported and skipped. Coordinates follow the\n"
      "scheme's dataset convention (ibug68: 1-based .pts, fgnet68: 0-based .pts, imm58: .asf).",
      {
          {"scheme", "SCHEME", "landmark scheme: ibug68, fgnet68 or imm58"},
          {"images", "DIR", "folder of training images"},
          {"annotations", "DIR", "folder of landmark files (default: beside the images)"},
          {"output", "FILE", "model file to write"},
          {"reference", "FILE", "build in the reference frame of this model or frame file"},
          {"texture-size", "PX", "width of the texture frame in pixels, for a new frame (default " +
                                 number_text(appearance_defaults.texture_width) + ")"},
          {"shape-modes", "N|auto", "keep N shape modes; auto (the default with fitting) chooses by validation"},
          {"variance", "F", "keep shape modes up to this fraction of variance (default " +
                            number_text(appearance_defaults.shape_modes.variance_fraction) + ")"},
          {"texture-modes", "N", "keep N texture modes"},
          {"texture-variance", "F", "keep texture modes up to this fraction (default " +
                                    number_text(appearance_defaults.texture_modes.variance_fraction) + ")"},
          {"appearance-modes", "N", "keep N combined appearance modes"},
          {"appearance-variance", "F", "keep appearance modes up to this fraction (default " +
                                       number_text(appearance_defaults.combined_modes.variance_fraction) + ")"},
          {"range", "A:B", "use only the annotated images A to B-1, in name order"},
          {"list", "FILE", "use only the images whose stems are listed in FILE, one a line"},
          {"mirror", "", "add left-right mirrored copies of every image"},
          {"eyelid-modes", "", "add a shape mode for each eyelid whose movement the shape modes kept do not hold"},
          {"point-origin", "0|1", "override the scheme's coordinate of the top-left pixel in .pts files"},
          {"no-fitting", "", "build the appearance model only, without the tracker's fitting data"},
          {"no-eye-textures", "", "learn no eye textures (a drawn blink then squashes the eye's texture)"},
          {"no-eyelids", "", "learn no eyelid regressions (the tracker then keeps the cascade's eyelids)"},
          {"eyelid-weight", "W", "eyes of a rare opening (blinks) count up to W times the commonest in the eyelid\n"
                                 "regressions; 1: all alike (default " +
                                     number_text(defaults.eyelid_training.max_opening_weight) + ")"},
          {"preset", "NAME",
           "start the fitting options from a preset; the fitting options given override it. generic:\n"
           "--features gradient --stages 24,32,40,48,56,64 --resolutions 0.5 (the shipped generic model\n"
           "adds a seventh stage: --stages 24,32,40,48,56,64,72)"},
          {"stages", "W,W,...", "feature frame width of each fitting stage (default " +
                                   number_list_text(fitting_defaults.stage_widths) + ")"},
          {"samples", "N", "simulated starts per image for learning the fitting (default " +
                              std::to_string(fitting_defaults.samples_per_image) + ")"},
          {"working-width", "PX", "face width the fitter works at (default " + number_text(fitting_defaults.working_face_width) + ")"},
          {"ridge", "R", "regularisation of the fitting regression (default " + number_text(fitting_defaults.ridge) + ")"},
          {"features", "KIND", "fitting features: grey, gradient or grey+gradient (default " +
                                   aam::feature_kind_name(fitting_defaults.features.kind) + ")"},
          {"feature-cell", "PX", "gradient features: cell size in feature-frame pixels (default " +
                                     std::to_string(fitting_defaults.features.cell) + ")"},
          {"feature-bins", "N", "gradient features: orientation bins over 360 degrees (default " +
                                    std::to_string(fitting_defaults.features.bins) + ")"},
          {"detector", "NAME",
           "face detector to calibrate, repeatable: an OpenCV cascade (haarcascade_frontalface_alt2.xml,\n"
           "lbpcascade_frontalface_improved.xml, ...), fr_detect.onnx (bash scripts/fetch-asset.sh fr_detect.onnx)\n"
           "or dlib-hog (default: " + std::string(aam::kHaarCascade) + ", and " + aam::kCnnDetector +
               " when it is found)",
           true},
          {"validation-every", "K", "for --shape-modes auto: validate on every K-th image (default " +
                                     std::to_string(defaults.validation_every) + ")"},
          {"seed", "N", "random seed of the simulated starts (default " + std::to_string(fitting_defaults.seed) + ")"},
          {"resolutions", "S,S,...", "also learn fitting from the images shrunk by these factors (< 1)"},
          {"rotations", "D,D,...", "also learn fitting from the images turned by these angles (degrees)"},
          {"side-light", "", "also learn fitting from the images lit from one side"},
          {"occlusion", "", "also learn fitting from the images with a third of the face covered"},
          {"outline-margin", "F", "fitting features also see this far outside the face outline (default " +
                                 number_text(fitting_defaults.outline_margin) + ")"},
          {"shape-limit", "SD", "how far fitted shape parameters may go, in standard deviations (default " +
                                number_text(fitting_defaults.shape_limit) + ")"},
          {"threads", "N", "threads for loading images (default: one per core)"},
          {"quiet", "", "print only the summary"},
      });
  if (!cl.parse(argc, argv)) return 0;
  cl.reject_positional();

  aam::LandmarkScheme scheme = [&] {
    try {
      return aam::scheme_by_name(cl.require("scheme"));
    } catch (const std::invalid_argument& e) {
      throw UsageError(e.what());
    }
  }();
  const aam::LandmarkScheme& registered = aam::scheme_by_name(scheme.name);
  if (cl.has("point-origin")) scheme.file_origin = cl.get_int("point-origin", 0, 0, 1);
  const std::string images_dir = cl.require("images");
  const std::string output = cl.require("output");

  aam::ModelTrainingOptions training;
  aam::TrainingOptions& options = training.appearance;
  aam::FitterTrainingOptions& fo = training.fitter;
  const bool fitting = !cl.has("no-fitting");
  const bool auto_modes = cl.get("shape-modes") == "auto" || (fitting && !cl.has("shape-modes") && !cl.has("variance"));
  if (auto_modes && !fitting) throw UsageError("--shape-modes auto chooses by fitting validation: not with --no-fitting");
  if (auto_modes && cl.has("variance")) throw UsageError("give --shape-modes or --variance, not both");
  training.fitting = fitting;
  training.eyelids = fitting && !cl.has("no-eyelids");
  training.eyelid_training.max_opening_weight =
      cl.get_double("eyelid-weight", training.eyelid_training.max_opening_weight, 1, 1000);
  training.choose_shape_modes = auto_modes;
  training.validation_every = cl.get_int("validation-every", training.validation_every, 2, 1000);
  if (!auto_modes)
    options.shape_modes = mode_selection(cl, "shape-modes", "variance", options.shape_modes.variance_fraction);
  options.texture_modes = mode_selection(cl, "texture-modes", "texture-variance", options.texture_modes.variance_fraction);
  options.combined_modes =
      mode_selection(cl, "appearance-modes", "appearance-variance", options.combined_modes.variance_fraction);
  options.texture_width = cl.get_double("texture-size", options.texture_width, 16, 1024);
  options.mirror = cl.has("mirror");
  options.eyelid_modes = cl.has("eyelid-modes");
  options.eye_textures = !cl.has("no-eye-textures");
  options.threads = cl.get_int("threads", 0, 0, 256);
  if (cl.has("reference")) {
    if (cl.has("texture-size")) throw UsageError("--texture-size comes from the reference frame; give one or the other");
    options.reference = aam::load_frame(cl.get("reference"));
    if (options.reference->scheme_name != scheme.name)
      throw std::runtime_error(cl.get("reference") + " is a frame of scheme " + options.reference->scheme_name +
                               ", not " + scheme.name);
  }
  if (cl.has("preset") && !aam::fitting_preset(cl.get("preset"), fo))
    throw UsageError("--preset is generic, not " + cl.get("preset"));
  if (cl.has("stages")) fo.stage_widths = cl.get_number_list("stages", 8, 256);
  fo.samples_per_image = cl.get_int("samples", fo.samples_per_image, 1, 1000);
  fo.working_face_width = cl.get_double("working-width", fo.working_face_width, 16, 512);
  fo.ridge = cl.get_double("ridge", fo.ridge, 1e-6, 100);
  if (cl.has("features")) {
    const std::string kind = cl.get("features");
    if (!aam::parse_feature_kind(kind, fo.features.kind))
      throw UsageError("--features is grey, gradient or grey+gradient, not " + kind);
  }
  fo.features.cell = cl.get_int("feature-cell", fo.features.cell, aam::kMinFeatureCell, aam::kMaxFeatureCell);
  fo.features.bins = cl.get_int("feature-bins", fo.features.bins, aam::kMinFeatureBins, aam::kMaxFeatureBins);
  fo.detectors = cl.get_all("detector");
  for (const auto& name : fo.detectors) {
    try {
      aam::default_detector_settings(name);
    } catch (const std::invalid_argument& e) {
      throw UsageError(e.what());
    }
  }
  fo.seed = static_cast<unsigned>(cl.get_int("seed", static_cast<int>(fo.seed), 0, 1 << 30));
  fo.shape_limit = cl.get_double("shape-limit", fo.shape_limit, 0.5, 100);
  fo.outline_margin = cl.get_double("outline-margin", fo.outline_margin, 0, 1);
  if (cl.has("resolutions")) fo.extra_resolutions = cl.get_number_list("resolutions", 0.05, 0.99);
  if (cl.has("rotations")) fo.extra_rotations = cl.get_number_list("rotations", -90, 90);
  if (cl.has("side-light")) fo.extra_side_light = true;
  if (cl.has("occlusion")) fo.extra_occlusion = true;
  fo.threads = options.threads;
  fo.mirror = options.mirror;
  {
    std::string cmd = "aamtool train";
    for (int i = 0; i < argc; ++i) cmd += std::string(" ") + argv[i];
    options.command = cmd;
  }

  aam::DatasetListing listing = aam::list_dataset(images_dir, cl.get("annotations"));
  if (cl.has("list")) {
    const auto stems = read_stem_list(cl.get("list"));
    std::vector<aam::AnnotatedImage> kept;
    for (const auto& a : listing.annotated)
      if (stems.count(aam::file_stem(a.image))) kept.push_back(a);
    listing.annotated = kept;
  }
  if (cl.has("range")) {
    const int size = static_cast<int>(listing.annotated.size());
    auto [a, b] = parse_range("range", cl.get("range"));
    a = std::min(a, size), b = b < 0 ? size : std::min(b, size);
    if (a >= b)
      throw UsageError("--range " + cl.get("range") + " selects no image of the " + std::to_string(size));
    listing.annotated = std::vector<aam::AnnotatedImage>(listing.annotated.begin() + a, listing.annotated.begin() + b);
  }
  const bool quiet = cl.has("quiet");
  if (!listing.unannotated.empty()) {
    std::cerr << "skipping " << listing.unannotated.size() << " image(s) without annotations:";
    for (size_t i = 0; i < listing.unannotated.size() && i < 5; ++i)
      std::cerr << " " << std::filesystem::path(listing.unannotated[i]).filename().string();
    std::cerr << (listing.unannotated.size() > 5 ? " ...\n" : "\n");
  }
  if (listing.annotated.size() < 2)
    throw std::runtime_error(images_dir + ": found " + std::to_string(listing.annotated.size()) +
                             " annotated image(s); training needs at least two");

  std::vector<aam::TrainingImage> images;
  Progress progress(!quiet);
  for (size_t i = 0; i < listing.annotated.size(); ++i) {
    const auto& a = listing.annotated[i];
    int w = 0, h = 0;
    if (a.annotation.size() > 4 && a.annotation.compare(a.annotation.size() - 4, 4, ".asf") == 0) {
      const cv::Mat img = read_image(a.image, cv::IMREAD_UNCHANGED);
      w = img.cols, h = img.rows;
    }
    images.push_back({a.image, aam::read_landmarks(a.annotation, scheme, w, h)});
    progress.update("reading annotations", static_cast<int>(i + 1), static_cast<int>(listing.annotated.size()));
  }
  options.progress = [&](const std::string& stage, int done, int total) { progress.update(stage, done, total); };

  const aam::TrainedModel trained = aam::train_model(registered, images, training);
  const aam::Model& model = trained.model;
  const aam::FitterTrainingReport& fit_report = trained.fitting_report;
  const aam::ShapeModeChoice& choice = trained.shape_mode_choice;
  progress.finish();
  aam::save_model(model, output);
  const auto bytes = std::filesystem::file_size(output);

  const auto& tf = *model.texture_frame;
  std::cout << "trained " << scheme.name << " model on " << model.info.image_count << " images"
            << (options.mirror ? " (and their mirror images)" : "") << " in " << std::fixed;
  std::cout.precision(1);
  std::cout << model.info.seconds << " s\n"
            << "  shape:      " << model.shape.modes() << " modes, "
            << percent(model.shape.variances.sum() / model.shape.total_variance) << " of variance\n"
            << "  texture:    " << model.texture.modes() << " modes, "
            << percent(model.texture.variances.sum() / model.texture.total_variance) << " of variance\n"
            << "  appearance: " << model.combined.modes() << " modes, "
            << percent(model.combined.variances.sum() / model.combined.total_variance) << " of variance\n"
            << "  texture frame: " << tf.width() << "x" << tf.height() << " pixels, " << tf.pixel_count()
            << " inside the mesh of " << model.reference_frame.triangles.size() << " triangles\n"
            << "  reference frame: " << model.reference_frame.id_string() << (cl.has("reference") ? " (given)" : " (new)") << "\n";
  if (model.fitting) {
    const aam::FittingData& fd = *model.fitting;
    std::cout.precision(4);
    if (!choice.errors.empty()) {
      std::cout << "  shape modes chosen by validation: " << choice.modes << " (validation error";
      for (const auto& [k, e] : choice.errors) std::cout << " " << k << ":" << e;
      std::cout << ")\n";
    }
    std::cout << "  fitting:    " << fd.stages.size() << " stages, " << fd.samples_per_image
              << " starts per image; error " << fit_report.start_error;
    for (double e : fit_report.stage_errors) std::cout << " -> " << e;
    std::cout << "\n";
    std::cout << "  fit quality: threshold " << fd.quality.threshold << " (good fits " << fd.quality.good_median
              << ", wrong fits " << fd.quality.bad_median << ", " << fit_report.bad_samples << " wrong fits seen, " << 100 * fit_report.quality_error_rate << "% misjudged)\n";
    for (const auto& d : fd.calibrations)
      std::cout << "  detector:   " << d.detector << " found the face in " << d.calibration_images << " of "
                << d.training_images << " images\n";
    if (!fd.eyelids.empty()) std::cout << "  eyelids:    " << fd.eyelids.stages.size() << " regression stages\n";
    std::cout.precision(1);
    std::cout << "  fitting trained in " << fd.training_seconds << " s\n";
  }
  std::cout
            << "  wrote " << output << " (" << human_bytes(static_cast<double>(bytes)) << ")\n";
  return 0;
}

}  // namespace aamtool
