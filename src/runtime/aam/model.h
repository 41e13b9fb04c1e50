// The trained Active Appearance Model: plain data plus the projections and
// reconstructions that define it. Fitting, transfer and rendering build on it.
//
// Appearance vectors (docs/method.md, section 1, "Combined model") are
// y = [w·s; g]: the shape s in the reference frame (2n coordinates) weighted
// by the frame's shape weight w, and the RGB texture g over the texture
// frame's pixels (3m values in [0, 1]).
// A model's orthonormal appearance basis is Y = blockdiag(Φ_s, Φ_t) Φ_c.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "aam/eye_texture.h"
#include "aam/fitting_data.h"
#include "aam/scheme.h"
#include "aam/shape.h"
#include "aam/similarity.h"
#include "aam/texture_frame.h"

namespace aam {

// Everything models of one scheme must share to be used together: appearance
// vectors of two models are comparable only when they are built in the same
// frame. Its id is a hash of all its fields.
struct ReferenceFrame {
  std::string scheme_name;
  Shape reference_shape;           // centred, unit RMS radius, reference units
  std::vector<Triangle> triangles;
  double texture_width = 0;        // pixels the reference shape spans in the texture frame
  double shape_weight = 1;         // w: weight of shape coordinates against texture values

  uint64_t id() const;
  std::string id_string() const;   // the id as 16 hex digits
};

// Throws std::invalid_argument, saying what is wrong, unless the frame is one
// that training could have made (docs/model-format.md, "Limits"): a finite
// reference shape, centred and of unit RMS radius, at most three times as
// tall as wide or as wide as tall, and counter-clockwise triangles of
// positive area that together cover between a quarter and all of the
// shape's bounding box. Checked before the texture frame is derived, so that
// a crafted file cannot make that frame huge.
void check_plausible(const ReferenceFrame& reference_frame);

// The area, in pixels, that the frame's triangles cover once the reference
// shape is scaled to `width_px` pixels wide: about the pixel count of the
// texture frame at that width, and a lower bound of a feature frame's (whose
// triangulation covers the face and more). Lets a reader check a frame
// against the sizes a file declares before building it.
double triangulated_area(const ReferenceFrame& reference_frame, double width_px);

struct ShapeModel {
  Eigen::VectorXd mean;       // 2n, in the reference frame
  Eigen::MatrixXd basis;      // 2n × k_s, orthonormal
  Eigen::VectorXd variances;  // k_s
  double total_variance = 0;

  int modes() const { return static_cast<int>(basis.cols()); }
  // Parameters of a shape already aligned to the reference frame.
  Eigen::VectorXd project(const Shape& aligned) const;
  Shape instance(const Eigen::VectorXd& params) const;
};

struct TextureModel {
  Eigen::VectorXf mean;       // 3m
  Eigen::MatrixXf basis;      // 3m × k_t, orthonormal
  Eigen::VectorXd variances;  // k_t
  double total_variance = 0;

  int modes() const { return static_cast<int>(basis.cols()); }
  Eigen::VectorXd project(const Eigen::Ref<const Eigen::VectorXf>& texture) const;
  // The same into `params`, with `centred` and `projected` as buffers: no
  // allocation once they have their sizes (for every tracked frame).
  void project(const Eigen::Ref<const Eigen::VectorXf>& texture, Eigen::VectorXf& centred,
               Eigen::VectorXf& projected, Eigen::VectorXd& params) const;
  Eigen::VectorXf instance(const Eigen::VectorXd& params) const;
};

// The joint PCA of weighted shape and texture parameters b = [w·p_s; p_t].
struct CombinedModel {
  Eigen::MatrixXd basis;      // (k_s + k_t) × k_c, orthonormal
  Eigen::VectorXd variances;  // k_c
  double total_variance = 0;

  int modes() const { return static_cast<int>(basis.cols()); }
};

struct TrainingInfo {
  int image_count = 0;        // annotated images used (mirrored copies not counted)
  bool mirrored = false;      // whether left-right flipped copies were added
  double seconds = 0;         // training time
  std::string created;        // ISO 8601 UTC time of training
  std::string tool_version;
  std::string command;        // how the model was trained
};

struct Model {
  const LandmarkScheme* scheme = nullptr;
  ReferenceFrame reference_frame;
  std::shared_ptr<const TextureFrame> texture_frame;  // derived from `reference_frame`
  ShapeModel shape;
  TextureModel texture;
  CombinedModel combined;
  TrainingInfo info;
  std::optional<FittingData> fitting;  // learnt fitting and detection data (section FITD)
  // Its eyes' texture at any opening (section eyet; empty: none learnt).
  EyeTextures eye_textures;

  int point_count() const { return scheme ? scheme->point_count : 0; }
  int pixel_count() const { return texture_frame ? texture_frame->pixel_count() : 0; }
  int appearance_modes() const { return combined.modes(); }
  // Dimension of an appearance vector, 2n + 3m.
  int appearance_dimension() const { return 2 * point_count() + 3 * pixel_count(); }

  // Appearance parameters ρ = Φ_cᵀ b of (shape, texture) parameters, and back.
  Eigen::VectorXd appearance_params(const Eigen::VectorXd& shape_params,
                                    const Eigen::VectorXd& texture_params) const;
  // The same into `rho`, with `b` as a buffer.
  void appearance_params(const Eigen::VectorXd& shape_params, const Eigen::VectorXd& texture_params,
                         Eigen::VectorXd& b, Eigen::VectorXd& rho) const;
  void split_appearance(const Eigen::VectorXd& rho, Eigen::VectorXd& shape_params,
                        Eigen::VectorXd& texture_params) const;

  // Synthesis: the shape (reference frame) and texture of appearance parameters.
  Shape shape_instance(const Eigen::VectorXd& rho) const;
  Eigen::VectorXf texture_instance(const Eigen::VectorXd& rho) const;

  // The full appearance vector y = [w·s; g] and its model: mean ȳ and the
  // orthonormal basis Y. Dense and large: for tests and small models.
  Eigen::VectorXd appearance_vector(const Shape& aligned_shape, const Eigen::VectorXf& texture) const;
  Eigen::VectorXd appearance_mean() const;
  Eigen::MatrixXd appearance_basis() const;
};

struct PixelLayout;

// Shape and texture parameters of the face at `shape` (image coordinates) in
// `image`: the shape aligned to the reference frame and projected, the texture
// sampled by the piecewise-affine warp and projected.
struct FaceProjection {
  Similarity2 pose;            // image → reference frame
  Eigen::VectorXd shape_params;
  Eigen::VectorXd texture_params;
  Eigen::VectorXd rho;         // appearance parameters ρ (docs/method.md, section 1)
};
FaceProjection project_face(const Model& model, const cv::Mat& image, const PixelLayout& layout,
                            const Shape& shape);

// The similarity that maps `shape` (image coordinates) onto the frame's
// reference shape, least squares with uniform weights.
Similarity2 alignment_to_reference(const ReferenceFrame& reference_frame, const Shape& shape);

// Whether models `a` and `b` can exchange appearance vectors; if not, `why`
// says what differs.
bool compatible(const Model& a, const Model& b, std::string* why = nullptr);

}  // namespace aam
