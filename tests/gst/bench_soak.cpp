// Soak benchmark of the aamfaceswap element (docs/reliability.md): resident
// memory at the start and end of a long run, on the no-face path (100,000
// frames of plain background) and on a tracked face (20,000 frames of a
// rendered face), through a GstHarness with the element's default models.
// Prints figures; never fails on them, only on a broken stream. Uses the
// element only through its pads, properties and messages.
//
//   bench_soak [NO_FACE_FRAMES [FACE_FRAMES]]
#include <gst/gst.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>
#include <unistd.h>

#include "gst_test_support.h"

using namespace gsttest;

namespace {

double resident_mb() {
  long pages = 0, resident = 0;
  std::ifstream("/proc/self/statm") >> pages >> resident;
  return static_cast<double>(resident) * static_cast<double>(sysconf(_SC_PAGESIZE)) / (1024.0 * 1024.0);
}

struct Soak {
  bool ok = true;
  int tracked = 0;
  double seconds = 0;
};

// Pushes `frames` copies of `frame`, printing resident memory after the
// first frame and at every tenth of the run.
Soak run(Harness& h, const TestFrame& frame, int frames, const char* what) {
  Soak s;
  const auto t0 = std::chrono::steady_clock::now();
  const int step = std::max(1, frames / 10);
  double first = 0;
  std::printf("%s: %d frames of %dx%d\n", what, frames, GST_VIDEO_INFO_WIDTH(&frame.info), GST_VIDEO_INFO_HEIGHT(&frame.info));
  for (int i = 0; i < frames; ++i) {
    const GstClockTime pts = static_cast<GstClockTime>(h.frame_number++) * 40 * GST_MSECOND;
    if (gst_harness_push(h.h, frame.buffer(pts)) != GST_FLOW_OK) {
      std::printf("  push failed at frame %d\n", i);
      s.ok = false;
      break;
    }
    GstBuffer* out = gst_harness_pull(h.h);
    if (!out) {
      std::printf("  no output at frame %d\n", i);
      s.ok = false;
      break;
    }
    gst_buffer_unref(out);
    for (const FrameMessage& m : h.collect()) s.tracked += m.tracked;
    if (i == 0) first = resident_mb();
    if ((i + 1) % step == 0 || i + 1 == frames)
      std::printf("  frame %6d: RSS %.1f MB\n", i + 1, resident_mb());
  }
  s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("  RSS start %.1f MB, end %.1f MB (%+.1f MB); %d of %d frames tracked; %.2f ms a frame\n", first,
              resident_mb(), resident_mb() - first, s.tracked, frames, 1000.0 * s.seconds / frames);
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  std::setvbuf(stdout, nullptr, _IOLBF, 0);  // progress as it comes, also into a log file
  gst_init(&argc, &argv);
  const int no_face_frames = argc > 1 ? std::atoi(argv[1]) : 100000;
  const int face_frames = argc > 2 ? std::atoi(argv[2]) : 20000;
  bool ok = true;
  std::printf("RSS at the start of the program: %.1f MB\n", resident_mb());
  {
    // Frames as small as a camera gives: the no-face path is the detector's.
    const TestFrame empty = make_frame(GST_VIDEO_FORMAT_BGRx, 320, 240, 0);
    Harness h;
    h.set_caps(empty.info);
    ok &= run(h, empty, no_face_frames, "no face").ok;
  }
  {
    const TestFrame face = make_frame(GST_VIDEO_FORMAT_BGRx, 640, 480, 90);
    Harness h;
    h.set_caps(face.info);
    const Soak s = run(h, face, face_frames, "tracked face");
    ok &= s.ok;
    if (s.tracked < face_frames / 2) std::printf("  note: the face was tracked in only %d frames\n", s.tracked);
  }
  std::printf("RSS at the end of the program: %.1f MB\n", resident_mb());
  gst_deinit();
  return ok ? 0 : 1;
}
