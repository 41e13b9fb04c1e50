// aamtool inspect: print a model's facts; render its mean and modes.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <functional>

#include "aam/model_io.h"
#include "render.h"
#include "cli.h"
#include "commands.h"
#include "frames.h"
#include "pictures.h"

namespace fs = std::filesystem;

namespace aamtool {
namespace {

// What --render draws unless told otherwise (one value for the help and the code).
constexpr int kDefaultRenderedModes = 4;
constexpr double kDefaultZoom = 3;

std::string fixed(double v, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

}  // namespace

int cmd_inspect(int argc, char** argv) {
  CommandLine cl("inspect", "FILE [--render DIR] [--modes N]",
                 "Prints what a model file holds. With --render, writes PNG pictures of the mean face and of\n"
                 "the first modes (appearance, shape and texture) at -2.5, 0 and +2.5 standard deviations.",
                 {
                     {"render", "DIR", "write pictures into DIR (created if missing)"},
                     {"modes", "N", "how many modes of each kind to render (default " + std::to_string(kDefaultRenderedModes) + ")"},
                     {"zoom", "Z", "picture size as a multiple of the texture frame (default " + number_text(kDefaultZoom) + ")"},
                     {"save-frame", "FILE", "write the model's reference frame to FILE, for train --reference"},
                 });
  if (!cl.parse(argc, argv)) return 0;
  if (cl.positional().size() != 1) throw UsageError("give exactly one model file");
  const std::string path = cl.positional()[0];
  const aam::Model m = aam::load_model(path);
  const auto& tf = *m.texture_frame;
  const auto bytes = fs::file_size(path);

  std::cout << path << " (" << human_bytes(static_cast<double>(bytes)) << ")\n"
            << "  scheme:          " << m.scheme->name << " (" << m.scheme->description << ", " << m.point_count()
            << " points)\n"
            << "  reference frame: " << m.reference_frame.id_string() << ", " << m.reference_frame.triangles.size()
            << " triangles, shape weight " << fixed(m.reference_frame.shape_weight, 3) << "\n"
            << "  texture frame:   " << tf.width() << "x" << tf.height() << " pixels, " << tf.pixel_count()
            << " inside (" << 3 * tf.pixel_count() << " RGB values)\n"
            << "  shape model:     " << m.shape.modes() << " modes, "
            << fixed(100 * m.shape.variances.sum() / m.shape.total_variance, 1) << "% of variance\n"
            << "  texture model:   " << m.texture.modes() << " modes, "
            << fixed(100 * m.texture.variances.sum() / m.texture.total_variance, 1) << "% of variance\n"
            << "  appearance:      " << m.combined.modes() << " modes, "
            << fixed(100 * m.combined.variances.sum() / m.combined.total_variance, 1) << "% of variance\n"
            << "  trained:         " << m.info.image_count << " images" << (m.info.mirrored ? " + mirror images" : "")
            << ", " << fixed(m.info.seconds, 1) << " s, " << m.info.created << ", aamfaceswap "
            << m.info.tool_version << "\n";
  if (!m.info.command.empty()) std::cout << "  command:         " << m.info.command << "\n";
  if (m.fitting) {
    const aam::FittingData& fd = *m.fitting;
    std::cout << "  fitting:         " << fd.stages.size() << " regression stages (frames";
    for (const auto& st : fd.stages) std::cout << " " << st.feature_width;
    std::cout << " px), working face " << fd.working_face_width << " px, outline margin " << fd.outline_margin
              << ", shape limit " << fd.shape_limit << " sd, " << fd.samples_per_image << " starts per image, "
              << fixed(fd.training_seconds, 1) << " s\n"
              << "  features:        ";
    for (size_t k = 0; k < fd.stages.size(); ++k)
      if (k == 0 || fd.stages[k].features != fd.stages[k - 1].features)
        std::cout << (k ? "; from stage " + std::to_string(k + 1) + " " : "")
                  << aam::feature_spec_text(fd.stages[k].features);
    std::cout << "\n"
              << "  fit quality:     threshold " << fixed(fd.quality.threshold, 3) << " (good fits "
              << fixed(fd.quality.good_median, 3) << ", wrong fits " << fixed(fd.quality.bad_median, 3) << ")\n";
    std::cout << "  eyelids:         ";
    if (fd.eyelids.empty()) {
      std::cout << "not refined (no eyelid regressions)\n";
    } else {
      std::cout << fd.eyelids.stages.size() << " regression stages (at most";
      for (const auto& st : fd.eyelids.stages) std::cout << " " << st.range;
      std::cout << " samples of " << aam::EyelidLayout::spacing << " eye-corner span each)\n";
    }
    for (const auto& d : fd.calibrations)
      std::cout << "  detector:        " << d.detector << ", found the face in " << d.calibration_images << " of "
                << d.training_images << " training images\n";
  } else {
    std::cout << "  fitting:         none (an appearance model only: it cannot track)\n";
  }
  std::cout << "  eye textures:    ";
  if (m.eye_textures.empty()) {
    std::cout << "none (a drawn blink squashes the eye's texture)\n";
  } else {
    std::cout << m.eye_textures.eyes.size() << " eyes (";
    for (size_t k = 0; k < m.eye_textures.eyes.size(); ++k) {
      const aam::EyeTexture& e = m.eye_textures.eyes[k];
      std::cout << (k ? "; " : "") << e.pixels.size() << " pixels, opening " << fixed(e.min_opening, 4) << " to "
                << fixed(e.max_opening, 4);
    }
    std::cout << ")\n";
  }
  std::cout << "  shape sd (first modes):";
  for (int k = 0; k < std::min(6, m.shape.modes()); ++k) std::cout << " " << fixed(std::sqrt(m.shape.variances[k]), 4);
  std::cout << "\n";

  if (cl.has("save-frame")) {
    aam::save_frame(m.reference_frame, cl.get("save-frame"));
    std::cout << "wrote the reference frame " << m.reference_frame.id_string() << " to " << cl.get("save-frame") << "\n";
  }
  if (!cl.has("render")) return 0;
  const std::string dir = cl.get("render");
  make_folder(dir);
  const int modes = cl.get_int("modes", kDefaultRenderedModes, 1, 100);
  const double zoom = cl.get_double("zoom", kDefaultZoom, 1, 16);

  const Eigen::VectorXd zero_c = Eigen::VectorXd::Zero(m.combined.modes());
  cv::Mat mean = aam::render_instance(m, m.shape_instance(zero_c), m.texture_instance(zero_c), zoom);
  write_image((fs::path(dir) / "mean.png").string(), mean);
  int written = 1;
  char name[64];
  for (int k = 0; k < std::min(modes, m.combined.modes()); ++k) {
    std::snprintf(name, sizeof name, "appearance_mode_%02d.png", k + 1);
    write_image((fs::path(dir) / name).string(), appearance_mode_strip(m, k, zoom));
    ++written;
  }
  for (int k = 0; k < std::min(modes, m.shape.modes()); ++k) {
    auto at = [&](double v) {
      Eigen::VectorXd p = Eigen::VectorXd::Zero(m.shape.modes());
      p[k] = v;
      return std::make_pair(m.shape.instance(p), Eigen::VectorXf(m.texture.mean));
    };
    std::snprintf(name, sizeof name, "shape_mode_%02d.png", k + 1);
    write_image((fs::path(dir) / name).string(),
              mode_strip(m, at, std::sqrt(m.shape.variances[k]), zoom, "shape mode " + std::to_string(k + 1)));
    ++written;
  }
  for (int k = 0; k < std::min(modes, m.texture.modes()); ++k) {
    auto at = [&](double v) {
      Eigen::VectorXd p = Eigen::VectorXd::Zero(m.texture.modes());
      p[k] = v;
      return std::make_pair(aam::shape_from_flat(m.shape.mean), m.texture.instance(p));
    };
    std::snprintf(name, sizeof name, "texture_mode_%02d.png", k + 1);
    write_image((fs::path(dir) / name).string(),
              mode_strip(m, at, std::sqrt(m.texture.variances[k]), zoom, "texture mode " + std::to_string(k + 1)));
    ++written;
  }
  std::cout << "wrote " << written << " pictures to " << dir << "\n";
  return 0;
}

}  // namespace aamtool
