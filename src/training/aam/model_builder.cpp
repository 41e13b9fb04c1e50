#include "aam/model_builder.h"

#include <chrono>
#include <cmath>
#include <ctime>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <stdexcept>

#include "aam/eye_texture_training.h"
#include "aam/eyelids.h"
#include "aam/parallel.h"
#include "aam/version.h"
#include "aam/warp.h"

namespace aam {

cv::Mat read_training_image(const TrainingImage& image) {
  cv::Mat colour = cv::imread(image.image_path, cv::IMREAD_COLOR);
  if (colour.empty()) throw std::runtime_error(image.image_path + ": cannot read image");
  return colour;
}

namespace {

Shape centred_unit(const Shape& s) {
  Shape c = s.rowwise() - s.colwise().mean();
  const double rms = std::sqrt(c.rowwise().squaredNorm().mean());
  if (!(rms > 0)) throw std::runtime_error("a training shape has all its points at one place");
  return c / rms;
}

std::string utc_now() {
  const std::time_t t = std::time(nullptr);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&t));
  return buf;
}

}  // namespace

Shape procrustes_mean(const std::vector<Shape>& shapes, int normalising_a, int normalising_b, int iterations) {
  if (shapes.size() < 2) throw std::runtime_error("Procrustes alignment needs at least two shapes");
  Shape mean = centred_unit(shapes[0]);
  for (int it = 0; it < iterations; ++it) {
    Shape sum = Shape::Zero(mean.rows(), 2);
    for (const auto& s : shapes) sum += umeyama<2>(s, mean).apply(s);
    Shape next = centred_unit(sum / static_cast<double>(shapes.size()));
    // Keep the mean's orientation from drifting between iterations.
    Similarity2 turn = umeyama<2>(next, mean);
    next = next * turn.rotation.transpose();
    const double change = (next - mean).norm();
    mean = next;
    if (change < 1e-12) break;
  }
  // Upright: the normalising points (eye corners or pupils) on a horizontal line.
  const Eigen::Vector2d d = mean.row(normalising_b) - mean.row(normalising_a);
  const double angle = -std::atan2(d.y(), d.x());
  Eigen::Matrix2d R;
  R << std::cos(angle), -std::sin(angle), std::sin(angle), std::cos(angle);
  return mean * R.transpose();
}

Shape align_to_frame(const ReferenceFrame& reference_frame, const Shape& shape) {
  return alignment_to_reference(reference_frame, shape).apply(shape);
}

Shape mirror_shape(const LandmarkScheme& scheme, const Shape& shape, int image_width) {
  Shape m(shape.rows(), 2);
  for (int i = 0; i < shape.rows(); ++i) {
    const int j = scheme.mirror[i];
    m(i, 0) = (image_width - 1) - shape(j, 0);
    m(i, 1) = shape(j, 1);
  }
  return m;
}

int add_eyelid_modes(const LandmarkScheme& scheme, const Eigen::MatrixXd& aligned_shapes, ShapeModel& shape) {
  EyelidPoints lids;
  if (!eyelid_points(scheme, lids) || aligned_shapes.rows() < 2) return 0;
  const Eigen::Index dim = shape.mean.size();
  const Eigen::MatrixXd centred = aligned_shapes.rowwise() - shape.mean.transpose();
  const Shape mean = shape_from_flat(shape.mean);
  int added = 0;
  // Per eye (four lid points each), its upper lid and its lower lid.
  for (int group = 0; group < 4; ++group) {
    Eigen::VectorXd lid = Eigen::VectorXd::Zero(dim);
    for (int k = 2 * group; k < 2 * group + 2; ++k) {
      const EyelidPoint& p = lids[static_cast<size_t>(k)];
      lid.segment<2>(2 * p.point) = lid_normal(eye_axis(mean, p));  // both points of the lid move together
    }
    lid.normalize();
    const Eigen::VectorXd residual = lid - shape.basis * (shape.basis.transpose() * lid);
    // A lid the kept modes already hold (nine tenths of its movement or
    // more) needs no mode of its own.
    if (residual.norm() < kEyelidModeResidual) continue;
    const Eigen::VectorXd mode = residual.normalized();
    const double variance = (centred * mode).squaredNorm() / static_cast<double>(aligned_shapes.rows() - 1);
    if (!(variance > 0)) continue;
    shape.basis.conservativeResize(Eigen::NoChange, shape.basis.cols() + 1);
    shape.basis.rightCols(1) = mode;
    shape.variances.conservativeResize(shape.variances.size() + 1);
    shape.variances(shape.variances.size() - 1) = variance;
    ++added;
  }
  return added;
}

Model build_model(const LandmarkScheme& scheme, const std::vector<TrainingImage>& images,
                  const TrainingOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  if (images.size() < 2) throw std::runtime_error("training needs at least two annotated images");
  for (const auto& im : images)
    if (im.shape.rows() != scheme.point_count || !im.shape.allFinite())
      throw std::invalid_argument(im.image_path + ": landmarks do not fit scheme " + scheme.name);
  auto report = [&](const std::string& stage, int done, int total) {
    if (options.progress) options.progress(stage, done, total);
  };

  // Load every image once: the shapes need the image width when mirrored.
  const int copies = options.mirror ? 2 : 1;
  const int n_images = static_cast<int>(images.size());
  std::vector<Shape> shapes(static_cast<size_t>(n_images) * copies);
  std::vector<cv::Mat> loaded(n_images);
  std::atomic<int> done{0};
  parallel_for(
      n_images,
      [&](int i) {
        loaded[i] = read_training_image(images[i]);
        shapes[copies * i] = images[i].shape;
        if (options.mirror) shapes[copies * i + 1] = mirror_shape(scheme, images[i].shape, loaded[i].cols);
        report("reading images", ++done, n_images);
      },
      options.threads);

  Model model;
  model.scheme = &scheme;
  if (options.reference) {
    if (options.reference->scheme_name != scheme.name)
      throw std::invalid_argument("the reference frame is for scheme " + options.reference->scheme_name +
                                  ", not " + scheme.name);
    model.reference_frame = *options.reference;
  } else {
    if (!(options.texture_width >= 16 && options.texture_width <= 1024))
      throw std::invalid_argument("texture width must be between 16 and 1024 pixels");
    model.reference_frame.scheme_name = scheme.name;
    model.reference_frame.reference_shape = procrustes_mean(shapes, scheme.normalising_a, scheme.normalising_b);
    model.reference_frame.triangles = delaunay_triangulation(model.reference_frame.reference_shape);
    model.reference_frame.texture_width = options.texture_width;
  }
  model.texture_frame = std::make_shared<TextureFrame>(model.reference_frame.reference_shape, model.reference_frame.triangles,
                                                       model.reference_frame.texture_width);
  const TextureFrame& tf = *model.texture_frame;

  // Shape model.
  const int n_samples = static_cast<int>(shapes.size());
  Eigen::MatrixXd shape_samples(n_samples, 2 * scheme.point_count);
  for (int i = 0; i < n_samples; ++i) shape_samples.row(i) = flat(align_to_frame(model.reference_frame, shapes[i])).transpose();
  PcaResult sp = pca(shape_samples, options.shape_modes);
  model.shape = {sp.mean, sp.basis, sp.variances, sp.total_variance};
  if (options.eyelid_modes) add_eyelid_modes(scheme, shape_samples, model.shape);

  // Texture model.
  const int texture_dim = 3 * tf.pixel_count();
  Eigen::MatrixXd texture_samples(n_samples, texture_dim);
  done = 0;
  parallel_for(
      n_images,
      [&](int i) {
        Eigen::VectorXf tex(texture_dim);
        sample_rgb(tf, shapes[copies * i], loaded[i], PixelLayout::bgr(), tex.data());
        texture_samples.row(copies * i) = tex.cast<double>().transpose();
        if (options.mirror) {
          cv::Mat flipped;
          cv::flip(loaded[i], flipped, 1);
          sample_rgb(tf, shapes[copies * i + 1], flipped, PixelLayout::bgr(), tex.data());
          texture_samples.row(copies * i + 1) = tex.cast<double>().transpose();
        }
        loaded[i].release();
        report("sampling textures", ++done, n_images);
      },
      options.threads);
  report("texture PCA", 0, 1);
  PcaResult tp = pca(texture_samples, options.texture_modes);
  model.texture = {tp.mean.cast<float>(), tp.basis.cast<float>(), tp.variances, tp.total_variance};
  report("texture PCA", 1, 1);
  if (options.eye_textures) model.eye_textures = learn_eye_textures(scheme, tf, shape_samples, texture_samples);

  // Shape weight: shape and texture carry equal total variance (Cootes et al.).
  if (!options.reference) {
    if (!(model.shape.total_variance > 0)) throw std::runtime_error("the training shapes do not vary");
    model.reference_frame.shape_weight = std::sqrt(model.texture.total_variance / model.shape.total_variance);
    if (!(model.reference_frame.shape_weight > 0)) model.reference_frame.shape_weight = 1.0;
  }

  // Combined model over b = [w·p_s; p_t].
  const int ks = model.shape.modes(), kt = model.texture.modes();
  Eigen::MatrixXd b(n_samples, ks + kt);
  b.leftCols(ks) = model.reference_frame.shape_weight * (shape_samples.rowwise() - sp.mean.transpose()) * model.shape.basis;
  b.rightCols(kt) = (texture_samples.rowwise() - tp.mean.transpose()) * tp.basis;
  PcaResult cp = pca_zero_mean(b, options.combined_modes);
  model.combined = {cp.basis, cp.variances, cp.total_variance};

  model.info.image_count = n_images;
  model.info.mirrored = options.mirror;
  model.info.created = utc_now();
  model.info.tool_version = AAM_VERSION;
  model.info.command = options.command;
  model.info.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return model;
}

}  // namespace aam
