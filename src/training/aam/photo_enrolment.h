// Enrolment from one photo: a target model whose identity (mean shape and
// texture) is the person in the photo and whose expression modes come from
// other people's person models, after Saragih, Lucey and Cohn (2011), "Real-
// time avatar animation from a single image", and the paper's remark that
// expression spaces are largely person-independent (docs/training.md,
// "Enrolling a person from one photo").
//
// How: each shipped person model (one person, many expressions) describes how
// that person's face changes: its appearance modes, in the shared reference
// frame. Pooled over people, those changes form an expression space
// (pooled_expression_space). The photo's face is fitted by the generic
// tracker; the expression space is added to it, as displacements of its
// shape and changes of its texture, and each sample is drawn back into the
// photo (expression_renderings). The model is trained on those pictures by
// the usual pipeline (train_model), so that it is a complete model: mean and
// modes, fitting cascade and detector calibrations, in the generic model's
// frame, pairing with the shipped models as source or target.
#pragma once

#include <Eigen/Dense>
#include <memory>
#include <opencv2/core.hpp>
#include <vector>

#include "aam/model.h"
#include "aam/training_pipeline.h"

namespace aam {

// Changes of a face's appearance in a reference frame, each column one mode
// at one standard deviation: shape displacements (reference frame
// coordinates, 2n) and texture changes (RGB in [0, 1], 3m).
struct ExpressionSpace {
  Eigen::MatrixXd shape;     // 2n × k
  Eigen::MatrixXf texture;   // 3m × k
  Eigen::VectorXd variances; // k, in the models' appearance metric (y = [w·s; g])
  double total_variance = 0;
  int modes() const { return static_cast<int>(shape.cols()); }
};

// The within-person appearance variation of `people` (person models, one
// person each, all compatible with each other), pooled with equal weight per
// person: the principal directions of the average of their appearance
// covariances, as many as explain `fraction` of it (at most `max_modes`).
// Throws std::invalid_argument for no models or incompatible ones.
ExpressionSpace pooled_expression_space(const std::vector<std::shared_ptr<const Model>>& people,
                                        double fraction = 0.95, int max_modes = 30);

// The photo's face as the generic tracker fits it: detected (more starts
// than a video frame gets) and fitted; `found` is false when no fit reaches
// the model's learnt quality threshold.
struct PhotoFace {
  bool found = false;
  Shape landmarks;  // image coordinates (0-based)
  double quality = 0;
  double threshold = 0;  // the quality a fit needed
};
PhotoFace fit_photo(std::shared_ptr<const Model> generic, const cv::Mat& photo_bgr);

struct PhotoRenderingOptions {
  // Pictures rendered: enough samples for a PCA of the expression space's
  // modes (a few tens) with the fitting's validation; few enough for a
  // photo to enrol in seconds.
  int count = 60;
  // Each sample's mode coefficients are normal, cut at this many standard
  // deviations: the extremes of what the person models saw, not beyond.
  double limit_sd = 2.0;
  unsigned seed = 1;
};

// Pictures of the photo's face (at `face`, image coordinates, in the model
// `frame`'s triangulation) making the expressions of `space`: the first is
// the photo's own face as fitted, the others random samples of the space.
// Each is the photo with the changed face drawn over it, labelled with the
// changed shape.
std::vector<LabelledImage> expression_renderings(const Model& frame_model, const ExpressionSpace& space,
                                                 const cv::Mat& photo_bgr, const Shape& face,
                                                 const PhotoRenderingOptions& options = {});

// The training options for a photo model: those of the person models
// (person_training_options) with a fixed share of shape variance instead of
// the choice by validation, which on renderings of one photo would measure
// the renderings, not the face, and cost most of the time.
ModelTrainingOptions photo_training_options(const Model& generic);

}  // namespace aam
