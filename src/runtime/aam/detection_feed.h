// Running a face detector for a tracker: on the caller's thread (stills,
// offline runs, tests: the same boxes every run) or on a thread of its own,
// so that a stream never waits for a detection: a frame is handed over when
// the detector is idle and its boxes are taken up by whichever frame comes
// after they are ready.
#pragma once

#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "aam/detector.h"
#include "aam/image_view.h"

namespace aam {

// What one detection found.
struct Detections {
  int64_t frame_index = -1;      // index of the video frame it was run on
  std::vector<cv::Rect> boxes;   // in that frame's coordinates, largest first
  double ms = 0;                 // the detector's own time
};

class DetectionFeed {
 public:
  // Takes the detector; with `background` it runs on a thread of its own.
  DetectionFeed(std::unique_ptr<FaceDetector> detector, bool background);
  ~DetectionFeed();
  DetectionFeed(const DetectionFeed&) = delete;
  DetectionFeed& operator=(const DetectionFeed&) = delete;

  bool background() const { return background_; }
  // Moves detection onto a thread of its own or back onto the caller's
  // (waiting for a background detection in progress to finish).
  void set_background(bool background);
  // Whether a detection can start now (always, on the caller's thread).
  bool idle() const;
  // Waits until the detection in progress, if any, has finished (its boxes
  // are then ready for take()). Returns at once when idle.
  void wait_until_idle() const;
  // Starts a detection of `frame` (index `index`): a copy, shrunk to about
  // the detector's working size, is made here, and the detector runs on it
  // now (caller's thread) or in the background. Ignored when not idle.
  void submit(const ImageView& frame, int64_t index);
  void submit(const cv::Mat& frame, const PixelLayout& layout, int64_t index) {
    submit(ImageView::packed(frame, layout), index);
  }
  // Shrinks `frame` as submit() would, and detects nothing: OpenCV sets up
  // its parallel loops for each thread and each function at its first use,
  // and the copy's buffers are new, so the first shrink on a thread takes 1.5
  // to 4 ms (a 720x576 frame, 2 cores) against 0.1 after. Called on the
  // thread that will submit frames, before the first one (the element: when
  // caps are set, on the streaming thread), no frame waits for it.
  void prepare_thread(const ImageView& frame);
  // Takes the newest finished detection, if one finished since the last
  // call: true and `out` filled. Never waits.
  bool take(Detections& out);
  // Drops a detection in progress or finished but not taken (after a seek or
  // a flush its boxes belong to another scene).
  void discard();
  // A detector failure (an exception in the background), "" if none: the
  // feed carries on without boxes from that frame.
  std::string last_error() const;

 private:
  void run();
  void detect_now(bool background);

  std::unique_ptr<FaceDetector> detector_;
  bool background_;
  // The frame handed over: written by the caller only while the detector is
  // idle, read by the detector only while busy.
  cv::Mat input_, scratch_;
  int input_factor_ = 1;
  int64_t input_index_ = -1;
  mutable std::mutex mutex_;
  std::condition_variable wake_;
  mutable std::condition_variable done_;  // a detection finished (busy_ went false)
  bool busy_ = false, stopping_ = false;
  uint64_t generation_ = 0, input_generation_ = 0;
  int submitter_core_ = -1;  // the core submit() ran on; a background detection starts off it
  bool ready_ = false;
  Detections result_;
  std::string error_;
  std::thread thread_;
};

// A colour frame (or a grey one, with PixelLayout::grey()) as
// BGR, averaged over factor × factor blocks, into `out` (`scratch` holds the
// shrunk frame in its own byte order; both are reallocated only when their
// size changes).
void shrink_to_bgr(const cv::Mat& frame, const PixelLayout& layout, int factor, cv::Mat& out, cv::Mat& scratch);

}  // namespace aam
