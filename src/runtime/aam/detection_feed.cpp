#include "aam/detection_feed.h"

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <opencv2/imgproc.hpp>

#include "aam/timing.h"

#ifdef __linux__
#include <sched.h>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>
#endif

namespace aam {
namespace {

// Frames are shrunk by a whole factor to at least this width before they are
// handed to the detector: the detectors work at 200-320 pixels across (the
// cascade shrinks further itself), and a smaller copy is quicker to make.
constexpr int kDetectionInputWidth = 320;

// How much nicer than the caller the detector's thread is. A frame must never
// wait for detection, but when the detector's thread and the streaming thread
// want the same core the scheduler lets the detector run out its time slice
// while the streaming thread waits: on a 2-core machine frames waited up to
// 5 ms at the hand-over (bench_multi_face, p99 4.5 ms), and 0.25 ms with the
// detector at nice 19. Ten steps nicer, the detector still gets a tenth of a
// contended core, so new faces are still found.
constexpr int kDetectorNiceness = 10;

// Lowers the calling thread's priority by `steps` (Linux: setpriority on a
// thread id changes that thread alone). Elsewhere, and if it fails, nothing.
void lower_this_threads_priority(int steps) {
#ifdef __linux__
  const id_t tid = static_cast<id_t>(syscall(SYS_gettid));
  errno = 0;
  const int now = getpriority(PRIO_PROCESS, tid);
  if (errno == 0) setpriority(PRIO_PROCESS, tid, std::min(19, now + steps));
#else
  (void)steps;
#endif
}

// The core the calling thread runs on, -1 if unknown.
int current_core() {
#ifdef __linux__
  return sched_getcpu();
#else
  return -1;
#endif
}

// Moves the calling thread off `core` onto another it may run on, if there
// is one: its affinity without that core for a moment (the kernel migrates
// it before the call returns), then as it was, so that the scheduler may
// still bring it back when the other cores are busier.
//
// Why: Linux may place a woken thread on the core of the thread that woke it
// even with another core idle (seen on a 2-core virtual machine that shows
// no shared cache, where the scheduler has no idle sibling to look for).
// Woken by the streaming thread's hand-over, the detector's thread then
// queued behind it and, under EEVDF, took that core for a whole scheduler
// tick (4 ms at 250 Hz) as soon as the streaming thread's slice ran out,
// however much nicer it was (nice 10 and SCHED_IDLE alike; traced with `perf
// sched`, bench_multi_face): every tenth frame or so took 4 ms longer while
// the other core idled. Stepped off, the detection runs on the idle core
// (about 0.04 ms of the streaming thread's core, the kernel's migration
// thread included). Kept off that core for the whole detection instead, it
// starved where the other cores were busy (another build on the machine: an
// unpaced 600-frame run found no face at all in two runs of three), since a
// thread ten steps nicer gets little of a busy core and none of the free one.
void step_off_core(int core) {
#ifdef __linux__
  cpu_set_t allowed;
  if (core < 0 || core >= CPU_SETSIZE || sched_getaffinity(0, sizeof allowed, &allowed) != 0 ||
      !CPU_ISSET(core, &allowed) || CPU_COUNT(&allowed) < 2 || sched_getcpu() != core)
    return;
  cpu_set_t others = allowed;
  CPU_CLR(core, &others);
  if (sched_setaffinity(0, sizeof others, &others) == 0) sched_setaffinity(0, sizeof allowed, &allowed);
#else
  (void)core;
#endif
}

}  // namespace

void shrink_to_bgr(const cv::Mat& frame, const PixelLayout& layout, int factor, cv::Mat& out, cv::Mat& scratch) {
  if (frame.depth() != CV_8U || frame.channels() != layout.channels)
    throw std::invalid_argument("shrink_to_bgr: image does not match its pixel layout");
  factor = std::max(1, factor);
  const cv::Size size(frame.cols / factor, frame.rows / factor);
  if (size.width < 1 || size.height < 1) {
    out.release();
    return;
  }
  const cv::Mat* src = &frame;
  if (factor > 1) {
    cv::resize(frame, scratch, size, 0, 0, cv::INTER_AREA);
    src = &scratch;
  }
  out.create(size, CV_8UC3);
  if (layout.channels == 1) {
    cv::cvtColor(*src, out, cv::COLOR_GRAY2BGR);
    return;
  }
  const int order[] = {layout.b, 0, layout.g, 1, layout.r, 2};
  cv::mixChannels(src, 1, &out, 1, order, 3);
}

DetectionFeed::DetectionFeed(std::unique_ptr<FaceDetector> detector, bool background)
    : detector_(std::move(detector)), background_(background) {
  if (!detector_) throw std::invalid_argument("a detection feed needs a detector");
  if (background_) thread_ = std::thread(&DetectionFeed::run, this);
}

void DetectionFeed::set_background(bool background) {
  if (background == background_) return;
  if (background) {
    if (!thread_.joinable()) thread_ = std::thread(&DetectionFeed::run, this);
  } else {
    std::unique_lock<std::mutex> lock(mutex_);
    done_.wait(lock, [this] { return !busy_; });
  }
  background_ = background;
}

DetectionFeed::~DetectionFeed() {
  if (!thread_.joinable()) return;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = true;
  }
  wake_.notify_all();
  thread_.join();
}

bool DetectionFeed::idle() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return !busy_;
}

void DetectionFeed::wait_until_idle() const {
  std::unique_lock<std::mutex> lock(mutex_);
  done_.wait(lock, [this] { return !busy_; });
}

namespace {

// A frame shrunk by `factor` for the detector, into `out` (packed frames via `scratch`).
void shrink_for_detection(const ImageView& frame, int factor, cv::Mat& out, cv::Mat& scratch) {
  if (frame.is_yuv())
    shrink_to_bgr(frame, frame.bounds(), factor, out);
  else
    shrink_to_bgr(frame.packed_mat(), frame.layout, factor, out, scratch);
}

int detection_factor(const ImageView& frame) { return std::max(1, frame.width / kDetectionInputWidth); }

}  // namespace

void DetectionFeed::prepare_thread(const ImageView& frame) {
  // Into the buffers a submit fills, which the first one then finds
  // allocated, unless a detection is reading them.
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (busy_) {
      cv::Mat shrunk, scratch;
      shrink_for_detection(frame, detection_factor(frame), shrunk, scratch);
      return;
    }
  }
  shrink_for_detection(frame, detection_factor(frame), input_, scratch_);
}

void DetectionFeed::submit(const ImageView& frame, int64_t index) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (busy_) return;
  }
  input_factor_ = detection_factor(frame);
  shrink_for_detection(frame, input_factor_, input_, scratch_);
  input_index_ = index;
  if (!background_) {
    detect_now(false);
    return;
  }
  {
    std::lock_guard<std::mutex> lock(mutex_);
    busy_ = true;
    input_generation_ = generation_;
    submitter_core_ = current_core();
  }
  wake_.notify_all();
}

void DetectionFeed::detect_now(bool background) {
  Detections found;
  found.frame_index = input_index_;
  std::string error;
  const auto t0 = std::chrono::steady_clock::now();
  try {
    if (!input_.empty()) found.boxes = detector_->detect(input_, PixelLayout::bgr());
  } catch (const std::exception& e) {
    error = e.what();
    found.boxes.clear();
  }
  found.ms = ms_since(t0);
  for (cv::Rect& b : found.boxes)
    b = cv::Rect(b.x * input_factor_, b.y * input_factor_, b.width * input_factor_, b.height * input_factor_);
  {
    // Held as briefly as can be: the streaming thread takes this lock for
    // every frame, and this thread, ten steps nicer, may be descheduled
    // while it holds it (so the waiters are woken after it is let go).
    std::lock_guard<std::mutex> lock(mutex_);
    busy_ = false;
    if (!background || input_generation_ == generation_) {  // else discarded meanwhile
      result_ = std::move(found);
      ready_ = true;
      if (!error.empty()) error_ = error;
    }
  }
  done_.notify_all();
}

void DetectionFeed::run() {
  lower_this_threads_priority(kDetectorNiceness);
  std::unique_lock<std::mutex> lock(mutex_);
  for (;;) {
    wake_.wait(lock, [this] { return stopping_ || busy_; });
    if (stopping_) return;
    const int submitter_core = submitter_core_;
    lock.unlock();
    step_off_core(submitter_core);
    detect_now(true);
    lock.lock();
  }
}

bool DetectionFeed::take(Detections& out) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!ready_) return false;
  std::swap(out, result_);
  ready_ = false;
  return true;
}

void DetectionFeed::discard() {
  std::lock_guard<std::mutex> lock(mutex_);
  ++generation_;
  ready_ = false;
}

std::string DetectionFeed::last_error() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return error_;
}

}  // namespace aam
