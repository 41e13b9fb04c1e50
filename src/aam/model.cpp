#include "aam/model.h"

#include <cstdio>
#include <cstring>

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
  Eigen::VectorXd b, c;
  appearance_params(shape_params, texture_params, b, c);
  return c;
}

void Model::appearance_params(const Eigen::VectorXd& shape_params, const Eigen::VectorXd& texture_params,
                              Eigen::VectorXd& b, Eigen::VectorXd& c) const {
  b.resize(shape_params.size() + texture_params.size());
  b << frame.shape_weight * shape_params, texture_params;
  c.noalias() = combined.basis.transpose() * b;
}

void Model::split_appearance(const Eigen::VectorXd& c, Eigen::VectorXd& shape_params,
                             Eigen::VectorXd& texture_params) const {
  const Eigen::VectorXd b = combined.basis * c;
  shape_params = b.head(shape.modes()) / frame.shape_weight;
  texture_params = b.tail(texture.modes());
}

Shape Model::shape_instance(const Eigen::VectorXd& c) const {
  Eigen::VectorXd ps, pt;
  split_appearance(c, ps, pt);
  return shape.instance(ps);
}

Eigen::VectorXf Model::texture_instance(const Eigen::VectorXd& c) const {
  Eigen::VectorXd ps, pt;
  split_appearance(c, ps, pt);
  return texture.instance(pt);
}

Eigen::VectorXd Model::appearance_vector(const Shape& aligned_shape, const Eigen::VectorXf& tex) const {
  Eigen::VectorXd y(appearance_dimension());
  y << frame.shape_weight * flat(aligned_shape), tex.cast<double>();
  return y;
}

Eigen::VectorXd Model::appearance_mean() const {
  Eigen::VectorXd y(appearance_dimension());
  y << frame.shape_weight * shape.mean, texture.mean.cast<double>();
  return y;
}

Eigen::MatrixXd Model::appearance_basis() const {
  Eigen::MatrixXd Y(appearance_dimension(), appearance_modes());
  Y.topRows(2 * point_count()) = shape.basis * combined.basis.topRows(shape.modes());
  Y.bottomRows(3 * pixel_count()) = texture.basis.cast<double>() * combined.basis.bottomRows(texture.modes());
  return Y;
}

Similarity2 alignment_to_reference(const ReferenceFrame& frame, const Shape& shape) {
  return umeyama<2>(shape, frame.reference_shape);
}

FaceProjection project_face(const Model& model, const cv::Mat& image, const PixelLayout& layout,
                            const Shape& shape) {
  FaceProjection p;
  p.pose = alignment_to_reference(model.frame, shape);
  p.shape_params = model.shape.project(p.pose.apply(shape));
  Eigen::VectorXf texture(3 * model.pixel_count());
  sample_rgb(*model.texture_frame, shape, image, layout, texture.data());
  p.texture_params = model.texture.project(texture);
  p.appearance = model.appearance_params(p.shape_params, p.texture_params);
  return p;
}

bool compatible(const Model& a, const Model& b, std::string* why) {
  auto refuse = [&](const std::string& reason) {
    if (why) *why = reason;
    return false;
  };
  if (a.frame.scheme_name != b.frame.scheme_name)
    return refuse("the models use different landmark schemes (" + a.frame.scheme_name + " and " +
                  b.frame.scheme_name + ")");
  if (a.frame.id() != b.frame.id()) {
    std::string detail;
    if (a.frame.texture_width != b.frame.texture_width)
      detail = "texture frames of different sizes";
    else if (a.frame.shape_weight != b.frame.shape_weight)
      detail = "different shape weights";
    else
      detail = "different reference shapes or triangulations";
    return refuse("the models were built in different reference frames (" + a.frame.id_string() + " and " +
                  b.frame.id_string() + ": " + detail +
                  "); train one with 'aamtool train --reference' on the other so they share a frame");
  }
  return true;
}

}  // namespace aam
