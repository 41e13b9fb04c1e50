// Enrolment: a person-specific model from a plain video (or a folder of
// photos) of one person, in the reference frame of the generic model that
// labels it, so that the new model pairs with the shipped ones as a source or
// a target (docs/training.md, "Enrolling a person").
//
// The steps, each usable alone: the generic tracker labels every frame and
// keeps the fits it can vouch for (EnrolmentLabeller); a greedy farthest-point
// selection keeps frames that differ in expression, pose and look and drops
// near-duplicates (select_diverse); the model is trained on the selection
// with the options the shipped person models use (person_training_options,
// train_model), every validation_every-th selected frame held back, and the
// new model's fitting error is measured on those (validate_model).
#pragma once

#include <Eigen/Core>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "aam/tracker.h"
#include "aam/training_pipeline.h"

namespace aam {

// How a labelled frame is summarised for the selection: the generic model's
// shape parameters and its first texture parameters, each in units of the
// generic model's standard deviation of that mode.
//
// Shape parameters are free of the face's position, size and in-plane turn,
// but not of its expression or of the head turning or nodding (those move the
// points non-rigidly): what a person model must see to fit them. The texture
// summary adds what the 68 points miss: closed eyes, teeth, light from
// another side. It is weighted less, since lighting drifts slowly through a
// clip and would otherwise fill the selection with frames of one expression
// under slightly different light.
struct FrameSummaryOptions {
  int texture_modes = 10;
  double texture_weight = 0.5;
};

// The summary of a fit of `generic` (r.state.params, r.texture_params).
Eigen::VectorXd frame_summary(const Model& generic, const TrackResult& r, const FrameSummaryOptions& options = {});

// A frame the generic tracker labelled and vouched for.
struct LabelledFrame {
  int index = 0;            // position in the input (0-based)
  Shape landmarks;          // image coordinates (0-based)
  double quality = 0;
  Eigen::VectorXd summary;  // frame_summary
};

// Labels frames with the generic model's tracker (the tracking core of
// `aamtool track`) and keeps the fits that can be vouched for: tracked, of
// quality at least the model's learnt threshold (not merely kept by the
// detector's confirmation below it), and from a track whose first fit, from
// a detector box, had starts that agreed (TrackerOptions::start_agreement; a
// track begun in doubt stays out until it is lost and found again). The rest
// are doubtful labels and are left out.
class EnrolmentLabeller {
 public:
  // `stills`: frames are unrelated photos, each detected afresh; otherwise
  // consecutive video frames, tracked. Throws as Tracker does.
  EnrolmentLabeller(std::shared_ptr<const Model> generic, bool stills, const FrameSummaryOptions& summary = {},
                    const TrackerOptions& tracking = {});

  // Labels the next frame (BGR); true when it is kept.
  bool add(const cv::Mat& frame);

  const std::vector<LabelledFrame>& kept() const { return kept_; }
  int frames() const { return frames_; }
  int tracked() const { return tracked_; }  // kept or doubtful
  const Model& generic() const { return tracker_.model(); }

 private:
  Tracker tracker_;
  bool stills_;
  FrameSummaryOptions summary_;
  std::vector<LabelledFrame> kept_;
  int frames_ = 0, tracked_ = 0;
};

// Greedy farthest-point selection: starts from the point nearest the mean of
// all (the most typical frame), then repeatedly adds the point farthest from
// every point chosen so far, until `max_count` are chosen or the farthest is
// nearer than `min_separation` to one already chosen (it and all the rest are
// near-duplicates). Returns indices into `points`, in the order chosen;
// `separation`, when given, receives the distance of the last one chosen to
// those before it (the spacing the selection reached).
//
// Why this selection: it covers the space of expressions and poses the clip
// shows evenly, whatever the time spent in each (a talking head is neutral
// most of the time; a few frames of a wide smile matter as much), it needs no
// number of clusters, and it is deterministic. Its known weakness, picking
// outliers first, is why only vouched-for fits reach it.
std::vector<int> select_diverse(const std::vector<Eigen::VectorXd>& points, int max_count, double min_separation,
                                double* separation = nullptr);

struct EnrolmentOptions {
  FrameSummaryOptions summary;
  // A few hundred frames: enough for a person's expressions (the shipped
  // cap12 model learnt from 669 frames of the same clip, most of them near
  // repeats), and few enough that training stays within the time budget
  // (training time grows linearly with the frames).
  int max_frames = 240;
  // Summaries nearer than this (in generic-model standard deviations) are
  // near-duplicates. Measured on the webcam clip (cap12, 25 fps): consecutive
  // frames lie 0.3 apart at the 10th percentile (a still face: fitting
  // noise), 0.8 at the median, 1.6 at the 90th; a frame lies 2.9 from the
  // clip's mean at the median. A frame nearer than a typical step of the
  // video to one already chosen adds nothing the training lacks.
  double min_separation = 0.8;
  // Every this many selected frames (in input order) one is held back from
  // training and the new model is fitted on it (validate_model).
  int validation_every = 10;
};

// The training options of the shipped person models (models/build-models.sh,
// cap12-ibug68.aam), in `generic`'s reference frame: 40 texture modes, every
// appearance mode, fitting features inside the face only (outline margin 0:
// the ring around the face changes when it is pasted on another head), shape
// modes chosen by validation, calibrations for the Haar cascade and the CNN
// face detector (when its network file is found: default_training_detectors).
ModelTrainingOptions person_training_options(const Model& generic);

// The fitting error of `model` on pictures it did not learn from, against
// their labels: each picture is detected and fitted afresh (as a still), so
// that the detector calibration is tested too.
struct ValidationResult {
  int pictures = 0;
  int fitted = 0;            // a face was found and tracked
  double mean_error = -1;    // normalised mean error (scheme's normalising distance) of the fitted ones
  double median_error = -1;
};
ValidationResult validate_model(std::shared_ptr<const Model> model, const std::vector<LabelledImage>& pictures);

// Which of `count` selected pictures (in input order) are held back for
// validation: every `every`-th, starting with the `every`-th (none when
// every < 2 or count < 2 * every).
std::vector<bool> held_back(int count, int every);

}  // namespace aam
