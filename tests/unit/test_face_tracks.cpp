// Tracking several faces at once, on frames rendered from the synthetic
// model: an id per face that stays with it, faces entering, leaving and
// coming back, no two tracks on one face, faces beyond max-faces, fits in
// doubt confirmed by detections, and a detector in the background that never
// holds a frame up.
#include <gtest/gtest.h>

#ifdef __linux__
#include <sched.h>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>
#endif
#include <cerrno>

#include <atomic>
#include <condition_variable>
#include <mutex>
#include <opencv2/imgproc.hpp>
#include <thread>

#include "aam/face_swap.h"
#include "aam/face_tracks.h"
#include "synthetic_world.h"

using namespace aam;
using namespace synthetic;

namespace {

const cv::Size kWide(480, 220);

// Face k of a frame: the synthetic mean face at x, moving by `dx` a frame.
FitState face_at(const Model& m, double x, double y = 110, double scale = 62) {
  return state_at(m, scale, 0.0, x, y, {});
}

cv::Mat frame_with(const Model& m, const std::vector<FitState>& faces, unsigned seed, cv::Size size = kWide) {
  cv::Mat frame = testing_support::synthetic_texture_image(size.width, size.height, seed);
  for (const FitState& f : faces) draw_face(m, f, frame);
  return frame;
}

std::vector<cv::Rect> boxes_for(const Model& m, const std::vector<FitState>& faces) {
  std::vector<cv::Rect> b;
  for (const FitState& f : faces) b.push_back(box_for(m, f));
  std::sort(b.begin(), b.end(), [](const cv::Rect& a, const cv::Rect& c) { return a.area() > c.area(); });
  return b;
}

MultiFaceTrackerOptions synchronous() {
  MultiFaceTrackerOptions o;
  o.background_detection = false;
  return o;
}

int tracked_count(const std::vector<TrackedFace>& faces) {
  return static_cast<int>(std::count_if(faces.begin(), faces.end(), [](const TrackedFace& f) { return f.fit.tracked; }));
}

// The tracked face whose centre is nearest to x (or null).
const TrackedFace* face_near(const std::vector<TrackedFace>& faces, double x) {
  const TrackedFace* best = nullptr;
  double best_d = 1e9;
  for (const TrackedFace& f : faces) {
    if (!f.fit.tracked) continue;
    const double d = std::abs(f.fit.landmarks.col(0).mean() - x);
    if (d < best_d) best_d = d, best = &f;
  }
  return best_d < 40 ? best : nullptr;
}

}  // namespace

TEST(MultiFaceTracker, TracksEveryFaceWithAnIdOfItsOwn) {
  const auto model = synthetic_model();
  const Model& m = *model;
  auto detector = std::make_unique<KnownFaceDetector>();
  KnownFaceDetector& det = *detector;
  MultiFaceTracker tracker(model, std::move(detector), synchronous());
  int left_id = 0, right_id = 0;
  for (int f = 0; f < 12; ++f) {
    SCOPED_TRACE("frame " + std::to_string(f));
    // The two faces drift towards each other, without meeting.
    const std::vector<FitState> faces = {face_at(m, 120 + 2.0 * f), face_at(m, 360 - 2.0 * f)};
    det.boxes = boxes_for(m, faces);
    const auto& tracked = tracker.track(frame_with(m, faces, 40 + f), PixelLayout::bgr());
    ASSERT_EQ(tracked_count(tracked), 2);
    const TrackedFace* left = face_near(tracked, 120 + 2.0 * f);
    const TrackedFace* right = face_near(tracked, 360 - 2.0 * f);
    ASSERT_TRUE(left && right);
    EXPECT_LT(error_of(m, left->fit.landmarks, shape_in_image(m, faces[0])), 0.03);
    EXPECT_LT(error_of(m, right->fit.landmarks, shape_in_image(m, faces[1])), 0.03);
    EXPECT_TRUE(left->vouched && right->vouched);
    if (f == 0) {
      EXPECT_TRUE(left->started && right->started);
      left_id = left->id, right_id = right->id;
      EXPECT_NE(left_id, right_id);
      EXPECT_GT(left_id, 0);
      EXPECT_GT(right_id, 0);
    } else {
      EXPECT_FALSE(left->started || right->started);
      EXPECT_EQ(left->id, left_id) << "an id stays with its face";
      EXPECT_EQ(right->id, right_id);
    }
  }
  // Both tracks full of room: the detector looked for new faces on its
  // schedule (every detect_interval frames), not in every frame.
  EXPECT_LE(det.calls, 1 + 12 / synchronous().detect_interval);
  EXPECT_GE(det.calls, 2);
}

TEST(MultiFaceTracker, AFaceThatEntersIsFoundOnTheSchedule) {
  const auto model = synthetic_model();
  const Model& m = *model;
  auto detector = std::make_unique<KnownFaceDetector>();
  KnownFaceDetector& det = *detector;
  MultiFaceTrackerOptions o = synchronous();
  o.detect_interval = 4;
  MultiFaceTracker tracker(model, std::move(detector), o);
  int found_at = -1;
  for (int f = 0; f < 10; ++f) {
    std::vector<FitState> faces = {face_at(m, 120)};
    if (f >= 2) faces.push_back(face_at(m, 360));
    det.boxes = boxes_for(m, faces);
    const auto& tracked = tracker.track(frame_with(m, faces, 60 + f), PixelLayout::bgr());
    if (found_at < 0 && tracked_count(tracked) == 2) {
      found_at = f;
      const TrackedFace* second = face_near(tracked, 360);
      ASSERT_TRUE(second);
      EXPECT_TRUE(second->started);
      EXPECT_EQ(second->id, 2);
    }
  }
  EXPECT_EQ(found_at, 4) << "found by the first scheduled detection after it entered (frames 0, 4, 8)";
}

TEST(MultiFaceTracker, ALostFaceTakesUpItsIdAgainWhereItWasLost) {
  const auto model = synthetic_model();
  const Model& m = *model;
  auto detector = std::make_unique<KnownFaceDetector>();
  KnownFaceDetector& det = *detector;
  MultiFaceTrackerOptions o = synchronous();
  o.linger_frames = 4;
  MultiFaceTracker tracker(model, std::move(detector), o);
  const std::vector<FitState> both = {face_at(m, 120), face_at(m, 360)}, left_only = {face_at(m, 120)};
  auto run = [&](const std::vector<FitState>& faces, int f) -> const std::vector<TrackedFace>& {
    det.boxes = boxes_for(m, faces);
    return tracker.track(frame_with(m, faces, 80 + f), PixelLayout::bgr());
  };
  const int right_id = face_near(run(both, 0), 360)->id;
  // Gone for three frames: it lingers where it was.
  for (int f = 1; f <= 3; ++f) {
    const auto& faces = run(left_only, f);
    ASSERT_EQ(tracked_count(faces), 1);
    const auto lingering = std::find_if(faces.begin(), faces.end(), [&](const TrackedFace& t) { return t.id == right_id; });
    ASSERT_NE(lingering, faces.end()) << "frame " << f;
    EXPECT_FALSE(lingering->fit.tracked);
    EXPECT_EQ(lingering->frames_lost, f);
    EXPECT_NEAR(lingering->region.x + 0.5 * lingering->region.width, 360, 10) << "its last region";
  }
  // Back where it was: the same track again (while a face lingers the
  // detector looks for it in every frame).
  const TrackedFace* back = face_near(run(both, 4), 360);
  ASSERT_TRUE(back);
  EXPECT_EQ(back->id, right_id);
  EXPECT_TRUE(back->started);
  // Gone for longer than it lingers: found again, it is someone new.
  for (int f = 5; f <= 10; ++f) run(left_only, f);
  const TrackedFace* fresh = nullptr;
  for (int f = 11; f <= 11 + o.detect_interval && !fresh; ++f) fresh = face_near(run(both, f), 360);
  ASSERT_TRUE(fresh) << "found by the next scheduled detection";
  EXPECT_NE(fresh->id, right_id);
}

TEST(MultiFaceTracker, NoTwoTracksOnOneFace) {
  const auto model = synthetic_model();
  const Model& m = *model;
  auto detector = std::make_unique<KnownFaceDetector>();
  KnownFaceDetector& det = *detector;
  MultiFaceTracker tracker(model, std::move(detector), synchronous());
  // The detector reports the face twice, a few pixels apart.
  const FitState face = face_at(m, 200);
  cv::Rect twin = box_for(m, face);
  twin.x += 4;
  det.boxes = {box_for(m, face), twin};
  const auto& first = tracker.track(frame_with(m, {face}, 5), PixelLayout::bgr());
  EXPECT_EQ(tracked_count(first), 1);
}

// A face slides across another and hides it: no two tracks ever sit on one
// face, the face in front keeps its id the whole way, and no track jumps
// from one person to the other.
TEST(MultiFaceTracker, AFaceSlidingAcrossAnotherKeepsItsOwnTrack) {
  const auto model = synthetic_model();
  const Model& m = *model;
  auto detector = std::make_unique<KnownFaceDetector>();
  KnownFaceDetector& det = *detector;
  MultiFaceTrackerOptions o = synchronous();
  o.detect_interval = 2;
  MultiFaceTracker tracker(model, std::move(detector), o);
  const cv::Size size(640, 220);
  det.full_width = size.width;
  int moving_id = -1, still_id = -1, moving_tracked = 0;
  const int frames = 30;
  for (int f = 0; f < frames; ++f) {
    SCOPED_TRACE("frame " + std::to_string(f));
    const double x = 110 + 14.0 * f;  // the moving face, drawn last: in front
    const FitState still = face_at(m, 330), moving = face_at(m, x);
    cv::Mat frame = testing_support::synthetic_texture_image(size.width, size.height, 300 + f);
    draw_face(m, still, frame);
    draw_face(m, moving, frame);
    // The detector sees the face in front, and the other one unless mostly hidden.
    det.boxes = {box_for(m, moving)};
    if (std::abs(x - 330) > 70) det.boxes.push_back(box_for(m, still));
    const auto& faces = tracker.track(frame, PixelLayout::bgr());
    for (size_t i = 0; i < faces.size(); ++i)
      for (size_t j = i + 1; j < faces.size(); ++j)
        if (faces[i].fit.tracked && faces[j].fit.tracked) {
          EXPECT_FALSE(same_face(faces[i].region, faces[j].region)) << "two tracks on one face";
        }
    if (f == 0) {
      moving_id = face_near(faces, x)->id;
      still_id = face_near(faces, 330)->id;
    }
    if (const TrackedFace* front = face_near(faces, x)) {
      ++moving_tracked;
      EXPECT_EQ(front->id, moving_id) << "the face in front keeps its id";
      EXPECT_LT(error_of(m, front->fit.landmarks, shape_in_image(m, moving)), 0.05);
    }
    if (std::abs(x - 330) > 140) {
      if (const TrackedFace* back = face_near(faces, 330)) {
        EXPECT_NE(back->id, moving_id) << "no jump";
      }
    }
  }
  EXPECT_GE(moving_tracked, frames - 1);
  EXPECT_NE(still_id, moving_id);
}

TEST(MultiFaceTracker, FacesBeyondMaxFacesAreReportedUntracked) {
  const auto model = synthetic_model();
  const Model& m = *model;
  auto detector = std::make_unique<KnownFaceDetector>();
  KnownFaceDetector& det = *detector;
  MultiFaceTrackerOptions o = synchronous();
  o.max_faces = 2;
  o.report_all_faces = true;
  o.detect_interval = 1;
  MultiFaceTracker tracker(model, std::move(detector), o);
  const cv::Size size(720, 220);
  det.full_width = size.width;
  const std::vector<FitState> faces = {face_at(m, 120), face_at(m, 360), face_at(m, 600)};
  det.boxes = boxes_for(m, faces);
  for (int f = 0; f < 3; ++f) {
    const auto& tracked = tracker.track(frame_with(m, faces, 90 + f, size), PixelLayout::bgr());
    EXPECT_EQ(tracked_count(tracked), 2);
    ASSERT_EQ(tracker.untracked().size(), 1u);
    const cv::Rect u = tracker.untracked()[0];
    bool is_a_tracked_face = false;
    for (const TrackedFace& t : tracked) is_a_tracked_face = is_a_tracked_face || same_face(t.region, u);
    EXPECT_FALSE(is_a_tracked_face) << "the untracked face is the third one";
  }
  // Fewer faces allowed while running: the youngest track goes.
  o.max_faces = 1;
  tracker.set_options(o);
  EXPECT_EQ(tracked_count(tracker.track(frame_with(m, faces, 95, size), PixelLayout::bgr())), 1);
  EXPECT_EQ(tracker.untracked().size(), 2u);
  o.max_faces = 0;
  EXPECT_THROW(tracker.set_options(o), std::invalid_argument);
}

// A face in doubt (part of it covered, its fit just under the threshold a
// new track needs) is kept while detections still see a face there, but
// only vouched for once a detection made since it fell into doubt does.
TEST(MultiFaceTracker, FitsInDoubtAreVouchedForOnlyWhenADetectionConfirmsThem) {
  const auto model = synthetic_model();
  const Model& m = *model;
  const FitState truth = state_at(m, 62, 0.02, 120, 110, {});
  const cv::Mat clean = render_frame(m, truth, {240, 220}, 41);
  cv::Mat covered = clean.clone();
  const Shape mouth = shape_in_image(m, truth).middleRows(48, 20);
  const cv::Point corner(static_cast<int>(mouth.col(0).minCoeff()), static_cast<int>(mouth.col(1).minCoeff()));
  cv::rectangle(covered, corner, corner + cv::Point(30, 16), cv::Scalar(128, 128, 128), cv::FILLED);
  // The qualities of the two, started from the detector's box.
  double clean_quality = 0, covered_quality = 0;
  {
    auto d = std::make_unique<KnownFaceDetector>();
    d->boxes = {box_for(m, truth)};
    MultiFaceTracker probe(model, std::move(d), synchronous());
    clean_quality = probe.track(clean, PixelLayout::bgr())[0].fit.quality;
    probe.reset();
    covered_quality = probe.track(covered, PixelLayout::bgr())[0].fit.quality;
  }
  ASSERT_GT(clean_quality, covered_quality + 0.01);
  MultiFaceTrackerOptions o = synchronous();
  o.tracker.quality_threshold =
      covered_quality + std::min(0.5 * o.tracker.keep_margin, 0.5 * (clean_quality - covered_quality));

  for (const bool detector_sees_it : {true, false}) {
    SCOPED_TRACE(detector_sees_it ? "the detector sees the face" : "the detector sees nothing");
    auto d = std::make_unique<KnownFaceDetector>();
    KnownFaceDetector& det = *d;
    MultiFaceTracker tracker(model, std::move(d), o);
    det.boxes = {box_for(m, truth)};
    ASSERT_TRUE(tracker.track(clean, PixelLayout::bgr())[0].vouched);
    if (!detector_sees_it) det.boxes.clear();
    const auto& faces = tracker.track(covered, PixelLayout::bgr());
    ASSERT_FALSE(faces.empty());
    EXPECT_EQ(faces[0].fit.tracked, detector_sees_it) << "quality " << faces[0].fit.quality;
    EXPECT_EQ(faces[0].vouched, detector_sees_it);
  }

  // In the background the confirmation comes a frame or more later: until
  // then the face is followed but not vouched for.
  MultiFaceTrackerOptions bg = o;
  bg.background_detection = true;
  auto d = std::make_unique<KnownFaceDetector>();
  d->boxes = {box_for(m, truth)};
  MultiFaceTracker tracker(model, std::move(d), bg);
  auto finish_detection = [&] { tracker.detection().wait_until_idle(); };
  EXPECT_TRUE(tracker.track(clean, PixelLayout::bgr()).empty()) << "nothing known before the first detection";
  finish_detection();
  const auto& started = tracker.track(clean, PixelLayout::bgr());
  ASSERT_EQ(started.size(), 1u) << "the boxes are taken up by the next frame";
  ASSERT_TRUE(started[0].fit.tracked);
  finish_detection();
  const auto& doubtful = tracker.track(covered, PixelLayout::bgr());
  ASSERT_TRUE(doubtful[0].fit.tracked);
  EXPECT_FALSE(doubtful[0].vouched) << "not yet confirmed";
  finish_detection();
  const auto& confirmed = tracker.track(covered, PixelLayout::bgr());
  ASSERT_TRUE(confirmed[0].fit.tracked);
  const bool vouched = confirmed[0].vouched;
  EXPECT_TRUE(vouched) << "confirmed by a later detection";
}

namespace {

// A detector that holds every detection until the test lets it go.
class GatedDetector : public KnownFaceDetector {
 public:
  std::vector<cv::Rect> detect(const cv::Mat& frame, const PixelLayout& layout) override {
    std::unique_lock<std::mutex> lock(mutex);
    ++waiting;
    changed.notify_all();
    changed.wait(lock, [this] { return open; });
    --waiting;
    return KnownFaceDetector::detect(frame, layout);
  }
  void release() {
    std::lock_guard<std::mutex> lock(mutex);
    open = true;
    changed.notify_all();
  }
  void wait_until_detecting() {
    std::unique_lock<std::mutex> lock(mutex);
    changed.wait(lock, [this] { return waiting > 0; });
  }
  std::mutex mutex;
  std::condition_variable changed;
  bool open = false;
  int waiting = 0;
};

}  // namespace

TEST(MultiFaceTracker, ABackgroundDetectionNeverHoldsAFrameUp) {
  const auto model = synthetic_model();
  const Model& m = *model;
  auto detector = std::make_unique<GatedDetector>();
  GatedDetector& det = *detector;
  MultiFaceTrackerOptions o;
  o.background_detection = true;
  MultiFaceTracker tracker(model, std::move(detector), o);
  const FitState truth = face_at(m, 120);
  det.boxes = {box_for(m, truth)};
  const cv::Mat frame = render_frame(m, truth, {240, 220}, 7);
  EXPECT_TRUE(tracker.track(frame, PixelLayout::bgr()).empty()) << "nothing known yet";
  det.wait_until_detecting();
  // The detector is held: frames still go through, without a face.
  for (int f = 0; f < 20; ++f) {
    EXPECT_EQ(tracked_count(tracker.track(frame, PixelLayout::bgr())), 0);
    EXPECT_FALSE(tracker.detection().idle());
  }
  det.release();
  tracker.detection().wait_until_idle();
  const auto& faces = tracker.track(frame, PixelLayout::bgr());
  ASSERT_EQ(tracked_count(faces), 1) << "the boxes are taken up by the next frame";
  EXPECT_TRUE(faces[0].started);
  EXPECT_LT(error_of(m, faces[0].fit.landmarks, shape_in_image(m, truth)), 0.03);
  // After a reset the boxes of a detection already running are dropped.
  tracker.reset();
  EXPECT_TRUE(tracker.track(frame, PixelLayout::bgr()).empty());
}

#ifdef __linux__
// The detector's thread is nicer than the caller's, so that the streaming
// thread is never kept waiting behind it for a time slice; detections on the
// caller's thread keep the caller's priority.
TEST(DetectionFeed, TheBackgroundDetectorYieldsToTheStreamingThread) {
  struct NicenessDetector : KnownFaceDetector {
    std::vector<cv::Rect> detect(const cv::Mat& frame, const PixelLayout& layout) override {
      errno = 0;
      niceness = getpriority(PRIO_PROCESS, static_cast<id_t>(syscall(SYS_gettid)));
      return KnownFaceDetector::detect(frame, layout);
    }
    std::atomic<int> niceness{-100};
  };
  const cv::Mat frame(120, 160, CV_8UC3, cv::Scalar(90, 120, 150));
  const int ours = getpriority(PRIO_PROCESS, static_cast<id_t>(syscall(SYS_gettid)));
  if (ours >= 19) GTEST_SKIP() << "this test runs at the lowest priority already";
  for (bool background : {true, false}) {
    auto detector = std::make_unique<NicenessDetector>();
    NicenessDetector& seen = *detector;
    DetectionFeed feed(std::move(detector), background);
    feed.submit(frame, PixelLayout::bgr(), 1);
    feed.wait_until_idle();
    if (background)
      EXPECT_GT(seen.niceness, ours) << "the background detector runs at the caller's priority";
    else
      EXPECT_EQ(seen.niceness, ours);
  }
}

// A background detection starts on another core than the thread that
// handed the frame over, where there is one: woken by it, Linux may queue
// the detector on that very core and give it a whole tick of it (4 ms) while
// another core idles. The detector's thread may use every core again after
// (so that it is not starved where the other cores are busy): handed over
// from the other core next, the detector runs on the first one.
TEST(DetectionFeed, TheBackgroundDetectorStartsOffTheSubmittersCore) {
  struct CoreDetector : KnownFaceDetector {
    std::vector<cv::Rect> detect(const cv::Mat& frame, const PixelLayout& layout) override {
      core = sched_getcpu();
      thread = static_cast<pid_t>(syscall(SYS_gettid));
      return KnownFaceDetector::detect(frame, layout);
    }
    std::atomic<int> core{-1};
    std::atomic<pid_t> thread{0};
  };
  cpu_set_t allowed;
  ASSERT_EQ(sched_getaffinity(0, sizeof allowed, &allowed), 0);
  std::vector<int> cores;
  for (int c = 0; c < CPU_SETSIZE && cores.size() < 2; ++c)
    if (CPU_ISSET(c, &allowed)) cores.push_back(c);
  if (cores.size() < 2) GTEST_SKIP() << "this test needs two cores to run on";

  auto detector = std::make_unique<CoreDetector>();
  CoreDetector& seen = *detector;
  DetectionFeed feed(std::move(detector), true);  // its thread may use every core
  const cv::Mat frame(120, 160, CV_8UC3, cv::Scalar(90, 120, 150));
  for (int round = 0; round < 2; ++round) {
    for (int core : cores) {
      cpu_set_t only;
      CPU_ZERO(&only);
      CPU_SET(core, &only);
      ASSERT_EQ(sched_setaffinity(0, sizeof only, &only), 0);
      ASSERT_EQ(sched_getcpu(), core);
      seen.core = -1;
      feed.submit(frame, PixelLayout::bgr(), 1);
      feed.wait_until_idle();
      EXPECT_NE(seen.core, -1);
      EXPECT_NE(seen.core, core) << "the detector ran on the core of the thread that handed the frame over";
      cpu_set_t after;
      ASSERT_EQ(sched_getaffinity(seen.thread, sizeof after, &after), 0);
      EXPECT_TRUE(CPU_EQUAL(&after, &allowed)) << "the detector's thread is still kept off a core";
    }
  }
  ASSERT_EQ(sched_setaffinity(0, sizeof allowed, &allowed), 0);
}
#endif

// wait_until_idle() returns once the detection in progress has finished, its
// boxes then ready to take; with nothing in progress (and on the caller's
// thread, where a detection never is) it returns at once.
TEST(DetectionFeed, WaitUntilIdleWaitsForTheDetectionInProgress) {
  const cv::Mat frame(120, 160, CV_8UC3, cv::Scalar(90, 120, 150));
  const std::vector<cv::Rect> boxes{{40, 30, 50, 50}};

  auto gated = std::make_unique<GatedDetector>();
  GatedDetector& det = *gated;
  det.boxes = boxes;
  DetectionFeed feed(std::move(gated), true);
  feed.wait_until_idle();  // nothing in progress
  feed.submit(frame, PixelLayout::bgr(), 7);
  det.wait_until_detecting();
  EXPECT_FALSE(feed.idle());
  std::atomic<bool> released{false};
  std::thread releaser([&] {
    released = true;
    det.release();
  });
  feed.wait_until_idle();
  EXPECT_TRUE(released) << "returned while the detector was held";
  EXPECT_TRUE(feed.idle());
  Detections found;
  ASSERT_TRUE(feed.take(found)) << "the boxes are ready once idle";
  EXPECT_EQ(found.frame_index, 7);
  EXPECT_EQ(found.boxes, boxes);
  releaser.join();

  auto known = std::make_unique<KnownFaceDetector>();
  known->boxes = boxes;
  DetectionFeed here(std::move(known), false);
  here.submit(frame, PixelLayout::bgr(), 3);
  here.wait_until_idle();
  ASSERT_TRUE(here.take(found));
  EXPECT_EQ(found.frame_index, 3);
}

// Readying a thread for frames of a format (the element, when caps are set)
// reads the frame and leaves it as it is, detects nothing and leaves no
// detection to take; frames submitted after are detected as before.
TEST(DetectionFeed, PreparingAThreadDetectsNothing) {
  for (bool background : {true, false}) {
    auto known = std::make_unique<KnownFaceDetector>();
    KnownFaceDetector& det = *known;
    det.boxes = {{40, 30, 50, 50}};
    DetectionFeed feed(std::move(known), background);
    std::vector<uint8_t> i420(641 * 479 + 2 * 321 * 240, 77);
    const ComponentView y{i420.data(), 1, 641, 0, 0}, cb{i420.data() + 641 * 479, 1, 321, 1, 1},
        cr{i420.data() + 641 * 479 + 321 * 240, 1, 321, 1, 1};
    const ImageView yuv = ImageView::ycbcr(641, 479, y, cb, cr, YuvCoefficients(YuvMatrix::bt601()));
    const std::vector<uint8_t> before = i420;
    feed.prepare_thread(yuv);
    cv::Mat packed(120, 160, CV_8UC3, cv::Scalar(90, 120, 150));
    const cv::Mat packed_before = packed.clone();
    feed.prepare_thread(ImageView::packed(packed, PixelLayout::bgr()));
    EXPECT_EQ(i420, before);
    EXPECT_EQ(cv::norm(packed, packed_before, cv::NORM_INF), 0.0);
    feed.wait_until_idle();
    Detections found;
    EXPECT_FALSE(feed.take(found)) << "background " << background;
    EXPECT_EQ(det.calls, 0);
    feed.submit(packed, PixelLayout::bgr(), 5);
    feed.wait_until_idle();
    ASSERT_TRUE(feed.take(found));
    EXPECT_EQ(found.frame_index, 5);
    EXPECT_EQ(det.calls, 1);
  }
}

// A face started from a box whose starts disagree is followed but not
// vouched for until a later box's starts agree on it. In the background that
// later box is of an earlier frame than the one being tracked: a face
// followed at a high quality must still have its box retried.
TEST(MultiFaceTracker, AFaceStartedInDoubtIsVouchedForByALaterBackgroundDetection) {
  const auto model = synthetic_model();
  const Model& m = *model;
  const FitState truth = state_at(m, 62, 0.0, 120, 110, {});
  const cv::Mat frame = render_frame(m, truth, {240, 220}, 43);
  const cv::Rect good_box = box_for(m, truth);
  MultiFaceTrackerOptions o;
  o.background_detection = true;
  // Starts agree only when they end within 0.4 % of the face's size, as
  // they do from the face's own box: from a box off to one side and too
  // large, they end on the face but spread out.
  o.tracker.start_agreement = o.tracker.confident_agreement = 0.004;
  auto d = std::make_unique<KnownFaceDetector>();
  KnownFaceDetector& det = *d;
  det.boxes = {cv::Rect(good_box.x + good_box.width * 15 / 100, good_box.y, good_box.width * 115 / 100,
                        good_box.height * 115 / 100)};
  MultiFaceTracker tracker(model, std::move(d), o);
  tracker.track(frame, PixelLayout::bgr());
  tracker.detection().wait_until_idle();
  const auto& started = tracker.track(frame, PixelLayout::bgr());
  ASSERT_EQ(started.size(), 1u);
  ASSERT_TRUE(started[0].fit.tracked);
  ASSERT_FALSE(started[0].vouched) << "the box's starts agreed: no doubt for this test to clear";
  ASSERT_GT(started[0].fit.quality, m.fitting->quality.threshold + o.tracker.verify_margin)
      << "followed at a quality above any doubt";
  det.boxes = {good_box};
  bool vouched = false;
  for (int f = 0; f < 10 && !vouched; ++f) {
    tracker.detection().wait_until_idle();
    const auto& faces = tracker.track(frame, PixelLayout::bgr());
    ASSERT_EQ(faces.size(), 1u);
    vouched = faces[0].fit.tracked && faces[0].vouched;
  }
  EXPECT_TRUE(vouched) << "a detection of the face's own box never cleared the doubt";
}
