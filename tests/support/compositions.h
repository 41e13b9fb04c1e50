// Multi-face footage composed at test time from the shared data (never
// stored): two people side by side, a 2 × 2 grid, a face sliding across
// another, one who leaves and comes back, a still photo beside a moving
// person. Every face's landmarks are known in every frame, so what the
// element does to each visible face can be checked.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "aam/face_swap.h"
#include "aam/shape.h"

namespace testing_support {

struct SceneFace {
  int person = 0;        // the same number in every frame for one person
  aam::Shape landmarks;  // in frame coordinates (any scheme: only their extent is used)
  cv::Rect box;          // their bounding box
  bool visible = true;   // wholly in view: inside the frame and not covered by another face
};

struct ComposedFrame {
  cv::Mat image;  // BGR
  std::vector<SceneFace> faces;
};

struct Composition {
  std::string name;
  int frames = 0;
  std::function<ComposedFrame(int)> frame;  // frame i, made on demand
};

// The compositions, from the shared data folder `data`.
std::vector<Composition> multi_face_compositions(const std::string& data);

// What a swapper did to the visible faces of a composition.
struct CompositionScore {
  int visible = 0;        // (frame, visible face) pairs
  int swapped = 0;        // ... with a swapped face on them
  int hidden = 0;         // ... swapped or concealed
  int pasted_twice = 0;   // faces with two swapped faces on them in one frame
  int id_changes = 0;     // times a person's swapped face changed track id between consecutive frames
  int wrong_person = 0;   // times a track id moved from one person to another
  std::vector<std::pair<int, int>> not_swapped;  // (frame, person) of visible faces not swapped
  double swapped_share() const { return visible ? static_cast<double>(swapped) / visible : 0; }
  double hidden_share() const { return visible ? static_cast<double>(hidden) / visible : 0; }
};

// Runs `swapper` over the composition and scores it; `on_frame` (if given)
// sees each output frame (its image swapped) with its reports and whether a
// visible face in it was not swapped.
using FrameHook = std::function<void(int, const ComposedFrame&, const std::vector<aam::FaceReport>&, bool missed)>;
CompositionScore score_composition(const Composition& c, aam::FaceSwapper& swapper, const FrameHook& on_frame = {});

}  // namespace testing_support
