#include "aam/training_pipeline.h"

#include <atomic>
#include <cstdio>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <stdexcept>

#include "aam/parallel.h"

namespace aam {

TrainedModel train_model(const LandmarkScheme& scheme, const std::vector<TrainingImage>& images,
                         const ModelTrainingOptions& options) {
  if (options.choose_shape_modes && !options.fitting)
    throw std::invalid_argument("shape modes are chosen by fitting validation: not without fitting");
  TrainingOptions appearance = options.appearance;
  if (options.choose_shape_modes) {
    if (options.shape_mode_candidates.empty()) throw std::invalid_argument("no shape mode candidates to choose from");
    // Enough modes for the largest candidate; the choice then keeps fewer.
    appearance.shape_modes = ModeSelection{options.shape_mode_candidates.back(), 1.0};
  }
  // Each step reads the images from their files itself (build_model for the
  // textures, calibrate_detectors, FittingTrainingSet): the training sets
  // hold thousands of photos, gigabytes decoded, and reading them again is a
  // small share of a step's time.
  TrainedModel out;
  out.model = build_model(scheme, images, appearance);
  if (!options.fitting) return out;

  FitterTrainingOptions fo = options.fitter;
  if (!fo.progress) fo.progress = appearance.progress;
  // Detectors first: one that cannot be made here fails before any image is read for fitting.
  const std::vector<DetectorCalibration> calibrations = calibrate_detectors(out.model, images, fo);
  const FittingTrainingSet set(out.model, images, fo);
  if (options.choose_shape_modes) {
    std::vector<int> candidates;
    for (int k : options.shape_mode_candidates)
      if (k <= out.model.shape.modes()) candidates.push_back(k);
    if (candidates.empty()) candidates.push_back(out.model.shape.modes());
    out.shape_mode_choice = choose_shape_modes(out.model, set, calibrations, fo, candidates, options.validation_every);
    // The final model keeps the chosen modes, in the same frame.
    appearance.shape_modes = ModeSelection::count(out.shape_mode_choice.modes);
    appearance.reference = out.model.reference_frame;
    out.model = build_model(scheme, images, appearance);
  }
  out.model.fitting = train_fitting(out.model, set, calibrations, fo, {}, {}, &out.fitting_report);
  if (options.eyelids) {
    EyelidTrainingOptions eo = options.eyelid_training;
    eo.mirror = fo.mirror;
    eo.seed = fo.seed;
    eo.threads = fo.threads;
    if (!eo.progress && appearance.progress)
      eo.progress = [&](int done, int total) { appearance.progress("learning eyelids", done, total); };
    out.model.fitting->eyelids = train_eyelids(scheme, images, eo);
  }
  return out;
}

TrainedModel train_model(const LandmarkScheme& scheme, const std::vector<LabelledImage>& images,
                         const ModelTrainingOptions& options, const std::string& scratch_dir) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::is_directory(scratch_dir, ec)) throw std::runtime_error(scratch_dir + ": no such folder");
  std::vector<TrainingImage> files(images.size());
  std::atomic<int> done{0};
  const int count = static_cast<int>(images.size());
  // PNG at the fastest compression: lossless, and a fraction of the training's time.
  const std::vector<int> png = {cv::IMWRITE_PNG_COMPRESSION, 1};
  parallel_for(
      count,
      [&](int i) {
        if (images[i].image.empty()) throw std::invalid_argument("training picture " + std::to_string(i) + " is empty");
        char name[32];
        std::snprintf(name, sizeof name, "image_%06d.png", i);
        const std::string path = (fs::path(scratch_dir) / name).string();
        if (!cv::imwrite(path, images[i].image, png)) throw std::runtime_error(path + ": cannot write image");
        files[i] = {path, images[i].shape};
        if (options.appearance.progress) options.appearance.progress("storing training pictures", ++done, count);
      },
      options.appearance.threads);
  return train_model(scheme, files, options);
}

}  // namespace aam
