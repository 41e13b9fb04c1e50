#include "aam/model.h"

#include <cmath>
#include <cstdio>
#include <cstring>
#include <stdexcept>

#include "aam/warp.h"

namespace aam {
namespace {

struct Fnv1a {
  uint64_t h = 1469598103934665603ull;
  void bytes(const void* data, size_t n) {
    const auto* p = static_cast<const unsigned char*>(data);
    for (size_t i = 0; i < n; ++i) h = (h ^ p[i]) * 1099511628211ull;
  }
  template <typename T>
  void value(const T& v) { bytes(&v, sizeof v); }
};

}  // namespace

uint64_t ReferenceFrame::id() const {
  Fnv1a f;
  f.bytes(scheme_name.data(), scheme_name.size());
  f.value(static_cast<int64_t>(reference_shape.rows()));
  f.bytes(reference_shape.data(), sizeof(double) * reference_shape.size());
  f.value(static_cast<int64_t>(triangles.size()));
  for (const auto& t : triangles)
    for (int k : t) f.value(static_cast<int32_t>(k));
  f.value(texture_width);
  f.value(shape_weight);
  return f.h;
}

void check_plausible(const ReferenceFrame& reference_frame) {
  const Shape& ref = reference_frame.reference_shape;
  auto refuse = [](const std::string& why) { throw std::invalid_argument("implausible reference shape: " + why); };
  if (ref.rows() < 3 || ref.cols() != 2) refuse("needs at least three 2-D points");
  if (!ref.allFinite()) refuse("holds NaN or infinite values");
  const Eigen::RowVector2d centre = ref.colwise().mean();
  const double rms = std::sqrt((ref.rowwise() - centre).rowwise().squaredNorm().mean());
  // Training makes both exact to rounding (Procrustes mean).
  if (!(centre.norm() <= 0.01 && std::abs(rms - 1) <= 0.01))
    refuse("not centred with unit RMS radius (centre " + std::to_string(centre.x()) + ", " +
           std::to_string(centre.y()) + ", radius " + std::to_string(rms) + ")");
  const double width = ref.col(0).maxCoeff() - ref.col(0).minCoeff();
  const double height = ref.col(1).maxCoeff() - ref.col(1).minCoeff();
  if (!(height <= 3 * width && width <= 3 * height))
    refuse("its height is " + std::to_string(height / width) + " times its width (a face is 1/3 to 3)");
  const double box = width * height;
  double covered = 0;
  for (size_t t = 0; t < reference_frame.triangles.size(); ++t) {
    const Triangle& tri = reference_frame.triangles[t];
    for (int k : tri)
      if (k < 0 || k >= ref.rows()) refuse("triangle " + std::to_string(t) + " has an index out of range");
    const Eigen::Vector2d a = ref.row(tri[0]), b = ref.row(tri[1]), c = ref.row(tri[2]);
    const double area = 0.5 * ((b - a).x() * (c - a).y() - (b - a).y() * (c - a).x());
    if (!(area > 1e-9 * box)) refuse("triangle " + std::to_string(t) + " is clockwise or has no area");
    covered += area;
  }
  if (!(covered >= 0.25 * box && covered <= box * (1 + 1e-9)))
    refuse("its triangles cover " + std::to_string(covered / box) +
           " of its bounding box (a triangulation of a face covers a quarter to all of it)");
}

double triangulated_area(const ReferenceFrame& reference_frame, double width_px) {
  const Shape& ref = reference_frame.reference_shape;
  const double width = ref.col(0).maxCoeff() - ref.col(0).minCoeff();
  double area = 0;
  for (const Triangle& tri : reference_frame.triangles) {
    const Eigen::Vector2d a = ref.row(tri[0]), b = ref.row(tri[1]), c = ref.row(tri[2]);
    area += 0.5 * std::abs((b - a).x() * (c - a).y() - (b - a).y() * (c - a).x());
  }
  return area * (width_px / width) * (width_px / width);
}

std::string ReferenceFrame::id_string() const {
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(id()));
  return buf;
}

Eigen::VectorXd ShapeModel::project(const Shape& aligned) const {
  return basis.transpose() * (flat(aligned) - mean);
}

Shape ShapeModel::instance(const Eigen::VectorXd& params) const {
  return shape_from_flat(mean + basis * params);
}

Eigen::VectorXd TextureModel::project(const Eigen::Ref<const Eigen::VectorXf>& texture) const {
  Eigen::VectorXf centred, projected;
  Eigen::VectorXd params;
  project(texture, centred, projected, params);
  return params;
}

void TextureModel::project(const Eigen::Ref<const Eigen::VectorXf>& texture, Eigen::VectorXf& centred,
                           Eigen::VectorXf& projected, Eigen::VectorXd& params) const {
  centred = texture - mean;
  projected.noalias() = basis.transpose() * centred;
  params = projected.cast<double>();
}

Eigen::VectorXf TextureModel::instance(const Eigen::VectorXd& params) const {
  return mean + basis * params.cast<float>();
}

Eigen::VectorXd Model::appearance_params(const Eigen::VectorXd& shape_params,
                                         const Eigen::VectorXd& texture_params) const {
  Eigen::VectorXd b, rho;
  appearance_params(shape_params, texture_params, b, rho);
  return rho;
}

void Model::appearance_params(const Eigen::VectorXd& shape_params, const Eigen::VectorXd& texture_params,
                              Eigen::VectorXd& b, Eigen::VectorXd& rho) const {
  b.resize(shape_params.size() + texture_params.size());
  b << reference_frame.shape_weight * shape_params, texture_params;
  rho.noalias() = combined.basis.transpose() * b;
}

void Model::split_appearance(const Eigen::VectorXd& rho, Eigen::VectorXd& shape_params,
                             Eigen::VectorXd& texture_params) const {
  const Eigen::VectorXd b = combined.basis * rho;
  shape_params = b.head(shape.modes()) / reference_frame.shape_weight;
  texture_params = b.tail(texture.modes());
}

Shape Model::shape_instance(const Eigen::VectorXd& rho) const {
  Eigen::VectorXd ps, pt;
  split_appearance(rho, ps, pt);
  return shape.instance(ps);
}

Eigen::VectorXf Model::texture_instance(const Eigen::VectorXd& rho) const {
  Eigen::VectorXd ps, pt;
  split_appearance(rho, ps, pt);
  return texture.instance(pt);
}

Eigen::VectorXd Model::appearance_vector(const Shape& aligned_shape, const Eigen::VectorXf& tex) const {
  Eigen::VectorXd y(appearance_dimension());
  y << reference_frame.shape_weight * flat(aligned_shape), tex.cast<double>();
  return y;
}

Eigen::VectorXd Model::appearance_mean() const {
  Eigen::VectorXd y(appearance_dimension());
  y << reference_frame.shape_weight * shape.mean, texture.mean.cast<double>();
  return y;
}

Eigen::MatrixXd Model::appearance_basis() const {
  Eigen::MatrixXd Y(appearance_dimension(), appearance_modes());
  Y.topRows(2 * point_count()) = shape.basis * combined.basis.topRows(shape.modes());
  Y.bottomRows(3 * pixel_count()) = texture.basis.cast<double>() * combined.basis.bottomRows(texture.modes());
  return Y;
}

Similarity2 alignment_to_reference(const ReferenceFrame& reference_frame, const Shape& shape) {
  return umeyama<2>(shape, reference_frame.reference_shape);
}

FaceProjection project_face(const Model& model, const cv::Mat& image, const PixelLayout& layout,
                            const Shape& shape) {
  FaceProjection p;
  p.pose = alignment_to_reference(model.reference_frame, shape);
  p.shape_params = model.shape.project(p.pose.apply(shape));
  Eigen::VectorXf texture(3 * model.pixel_count());
  sample_rgb(*model.texture_frame, shape, image, layout, texture.data());
  p.texture_params = model.texture.project(texture);
  p.rho = model.appearance_params(p.shape_params, p.texture_params);
  return p;
}

bool compatible(const Model& a, const Model& b, std::string* why) {
  auto refuse = [&](const std::string& reason) {
    if (why) *why = reason;
    return false;
  };
  if (a.reference_frame.scheme_name != b.reference_frame.scheme_name)
    return refuse("the models use different landmark schemes (" + a.reference_frame.scheme_name + " and " +
                  b.reference_frame.scheme_name + ")");
  if (a.reference_frame.id() != b.reference_frame.id()) {
    std::string detail;
    if (a.reference_frame.texture_width != b.reference_frame.texture_width)
      detail = "texture frames of different sizes";
    else if (a.reference_frame.shape_weight != b.reference_frame.shape_weight)
      detail = "different shape weights";
    else
      detail = "different reference shapes or triangulations";
    return refuse("the models were built in different reference frames (" + a.reference_frame.id_string() + " and " +
                  b.reference_frame.id_string() + ": " + detail +
                  "); train one with 'aamtool train --reference' on the other so they share a frame");
  }
  return true;
}

}  // namespace aam
