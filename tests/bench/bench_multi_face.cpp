// Benchmark of several faces (skips without the shared data). Prints:
// - the per-frame cost on one core of 1, 2 and 4 faces in a 720x576 frame
//   (Talking Face frames tiled), with detection in the background as from a
//   camera: the cost of the first face and of each further one;
// - how long frames wait for detection on the streaming thread (handing a
//   frame to the detector; never the detection itself);
// - the compositions of tests/support/compositions.h played at 25 fps with
//   detection in the background, as a live camera would give them: the share
//   of visible faces swapped, and hidden with conceal=blur.
// Never fails on figures.
#include <chrono>
#include <cstdio>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <thread>

#ifdef __linux__
#include <sys/resource.h>
#endif

#include "aam/face_swap.h"
#include "aam/statistics.h"
#include "compositions.h"
#include "test_support.h"

using namespace aam;
using namespace testing_support;

namespace {

// Talking Face frame i as `tiles` copies of different frames in a 720x576 picture.
cv::Mat tiled(const std::string& data, int i, int tiles) {
  auto frame = [&](int k) {
    char name[64];
    std::snprintf(name, sizeof name, "/fgnet_talking_face/images/franck_%05d.jpg", (i + 150 * k) % 600);
    return cv::imread(data + name, cv::IMREAD_COLOR);
  };
  if (tiles == 1) return frame(0);
  cv::Mat out(576, 720, CV_8UC3, cv::Scalar(110, 110, 110));
  const int columns = 2, rows = tiles > 2 ? 2 : 1;
  const cv::Size cell(720 / columns, 576 / 2);
  for (int k = 0; k < tiles; ++k) {
    cv::Mat small;
    cv::resize(frame(k), small, cell, 0, 0, cv::INTER_AREA);
    const int y = rows == 1 ? 576 / 4 : (k / columns) * cell.height;
    small.copyTo(out(cv::Rect((k % columns) * cell.width, y, cell.width, cell.height)));
  }
  return out;
}

// How often the calling thread was switched off its core so far:
// voluntarily (it blocked, e.g. on a lock) and involuntarily (preempted).
struct ContextSwitches {
  long voluntary = 0, involuntary = 0;
};

ContextSwitches context_switches() {
  ContextSwitches c;
#ifdef __linux__
  rusage u{};
  if (getrusage(RUSAGE_THREAD, &u) == 0) c = {u.ru_nvcsw, u.ru_nivcsw};
#endif
  return c;
}

}  // namespace

int main() {
  const std::string data = require_shared_data({"fgnet_talking_face", "webcam_cap12", "ibug_300w_helen_testset", "imm_face_db"});
  cv::setNumThreads(1);
  const auto generic = shipped_model("generic-ibug68.aam");
  const auto franck = shipped_model("franck-ibug68.aam"), cap12 = shipped_model("cap12-ibug68.aam");
  std::printf("Several faces: source generic-ibug68, targets franck-ibug68 and cap12-ibug68 in turn, one core\n\n");

  std::printf("Per-frame cost at 720x576, detection in the background (the streaming thread's share), median ms\n");
  std::printf("[one face <= 1.3 ms; each further face <= 0.8 ms; no frame waits > 1 ms for detection]\n");
  double one_face = 0;
  for (int tiles : {1, 2, 4}) {
    SwapOptions o;
    o.background_detection = true;
    FaceSwapper swapper(generic, {franck, cap12}, o);
    // As the element does when caps are set (FaceSwapper::prepare_thread).
    const cv::Mat first = tiled(data, 0, tiles);
    swapper.prepare_thread(ImageView::packed(first, PixelLayout::bgr()));
    std::vector<double> total, detect, track, composite;
    int frames_with_all = 0;
    // Frames that blocked (waited on a lock) or were preempted, and of the
    // frames whose detection hand-over took over 1 ms, those that did either.
    int blocked = 0, preempted = 0, long_waits = 0, long_blocked = 0, long_preempted = 0;
    for (int i = 0; i < 300; ++i) {
      cv::Mat frame = tiled(data, i, tiles);
      const ContextSwitches before = context_switches();
      swapper.process(frame, PixelLayout::bgr());
      const ContextSwitches after = context_switches();
      const SwapTimings& t = swapper.timings();
      detect.push_back(t.detect_ms);
      const bool did_block = after.voluntary > before.voluntary, was_preempted = after.involuntary > before.involuntary;
      blocked += did_block;
      preempted += was_preempted;
      if (t.detect_ms > 1.0) {
        ++long_waits;
        long_blocked += did_block;
        long_preempted += was_preempted;
      }
      // Paced a little, so that the detector thread (on the other core)
      // keeps up as it would with a camera.
      std::this_thread::sleep_for(std::chrono::milliseconds(8));
      if (t.swapped != tiles) continue;
      ++frames_with_all;
      total.push_back(t.total_ms);
      track.push_back(t.track_ms);
      composite.push_back(t.transfer_ms + t.composite.total());
    }
    const double median = percentile(total, 50);
    if (tiles == 1) one_face = median;
    std::printf("  %d face(s): %3d frames with every face swapped; total %.3f ms (p95 %.3f): tracking %.3f, "
                "transfer+compositing %.3f; per further face %.3f ms; detection wait max %.3f ms (p99 %.3f)\n",
                tiles, frames_with_all, median, percentile(total, 95), percentile(track, 50), percentile(composite, 50),
                tiles > 1 ? (median - one_face) / (tiles - 1) : 0.0, percentile(detect, 100), percentile(detect, 99));
    std::printf("            frames that blocked %d, were preempted %d; hand-overs over 1 ms %d (blocked %d, preempted %d)\n",
                blocked, preempted, long_waits, long_blocked, long_preempted);
  }

  std::printf("\nCompositions played at 25 fps, detection in the background (as from a camera)\n");
  std::printf("  %-40s %7s %9s %9s %9s\n", "composition", "faces", "swapped", "blurred", "wait max");
  for (const Composition& c : multi_face_compositions(data)) {
    double shares[2] = {0, 0}, wait = 0;
    int visible = 0;
    for (int pass = 0; pass < 2; ++pass) {
      SwapOptions o;
      o.background_detection = true;
      if (pass == 1) o.conceal = ConcealMode::Blur;
      FaceSwapper swapper(generic, {franck, cap12}, o);
      if (c.frames > 0) swapper.prepare_thread(ImageView::packed(c.frame(0).image, PixelLayout::bgr()));
      auto next = std::chrono::steady_clock::now();
      const CompositionScore s = score_composition(c, swapper, [&](int, const ComposedFrame&, const std::vector<FaceReport>&, bool) {
        wait = std::max(wait, swapper.timings().detect_ms);
        next += std::chrono::milliseconds(40);
        std::this_thread::sleep_until(next);
      });
      shares[pass] = pass == 0 ? s.swapped_share() : s.hidden_share();
      visible = s.visible;
    }
    std::printf("  %-40s %7d %8.1f%% %8.1f%% %7.3f ms\n", c.name.c_str(), visible, 100 * shares[0], 100 * shares[1], wait);
  }
  return 0;
}
