// Several faces through the element: a track id, a target, a message entry
// and a region-of-interest meta per face; target-models given in turn;
// conceal hiding the faces that are not swapped; detection in the
// background never holding a frame up.
#include <algorithm>
#include <chrono>
#include <set>

#include "gst_test_support.h"

using namespace gsttest;

namespace {

// Two mean faces side by side in a 1280 × 480 frame.
TestFrame two_faces(GstVideoFormat format = GST_VIDEO_FORMAT_BGRx) {
  TestFrame f = make_frame(format, 1280, 480, 90, nullptr, {150, 120, 90}, nullptr, 320, 240);
  add_face(f, 90, 960, 240);
  return f;
}

std::vector<GstVideoRegionOfInterestMeta*> face_metas(GstBuffer* buf) {
  std::vector<GstVideoRegionOfInterestMeta*> metas;
  gpointer state = nullptr;
  while (GstMeta* m = gst_buffer_iterate_meta_filtered(buf, &state, GST_VIDEO_REGION_OF_INTEREST_META_API_TYPE))
    metas.push_back(reinterpret_cast<GstVideoRegionOfInterestMeta*>(m));
  return metas;
}

const FaceMessage* face_at(const FrameMessage& m, double cx) {
  for (const FaceMessage& f : m.faces)
    if (f.tracked && std::abs(f.region.x + 0.5 * f.region.width - cx) < 60) return &f;
  return nullptr;
}

}  // namespace

TEST_F(ElementTest, EveryFaceHasAnIdATargetAMessageEntryAndAMeta) {
  const TestFrame frame = two_faces();
  Harness h({{"target-models", "<" + model_path("franck-ibug68.aam") + ", " + model_path("cap12-ibug68.aam") + ">"}});
  h.set_caps(frame.info);
  int left_id = -1, right_id = -1, left_target = -1;
  for (int i = 0; i < 4; ++i) {
    SCOPED_TRACE("frame " + std::to_string(i));
    GstBuffer* out = h.process(frame);
    ASSERT_NE(out, nullptr);
    const std::vector<FrameMessage> messages = h.collect();
    ASSERT_EQ(messages.size(), 1u);
    const FrameMessage& m = messages[0];
    EXPECT_TRUE(m.tracked);
    ASSERT_EQ(m.faces.size(), 2u);
    const FaceMessage* left = face_at(m, 320);
    const FaceMessage* right = face_at(m, 960);
    ASSERT_TRUE(left && right);
    for (const FaceMessage* f : {left, right}) {
      EXPECT_TRUE(f->swapped);
      EXPECT_FALSE(f->concealed);
      EXPECT_TRUE(f->vouched);
      EXPECT_GT(f->id, 0);
      EXPECT_EQ(f->landmarks, 136u);
      EXPECT_EQ(f->started, i == 0);
    }
    EXPECT_NE(left->id, right->id);
    EXPECT_NE(left->target, right->target) << "target-models are given in turn";
    if (i == 0) left_id = left->id, right_id = right->id, left_target = left->target;
    EXPECT_EQ(left->id, left_id);
    EXPECT_EQ(right->id, right_id);
    EXPECT_EQ(left->target, left_target);
    // One meta per face, carrying its id.
    const auto metas = face_metas(out);
    ASSERT_EQ(metas.size(), 2u);
    std::set<int> ids;
    for (auto* meta : metas) {
      EXPECT_EQ(g_quark_to_string(meta->roi_type), std::string("face"));
      ids.insert(meta->id);
      const GstStructure* p = gst_video_region_of_interest_meta_get_param(meta, "aamfaceswap");
      ASSERT_NE(p, nullptr);
      EXPECT_STREQ(gst_structure_get_string(p, "outcome"), "swapped");
    }
    EXPECT_EQ(ids, (std::set<int>{left_id, right_id}));
    // Both faces changed.
    const ByteDiff d = compare_bytes(frame, buffer_bytes(out), cv::Rect(0, 0, 1280, 480));
    EXPECT_GT(d.colour_inside, 1000);
    EXPECT_EQ(d.other, 0);
    gst_buffer_unref(out);
  }
}

TEST_F(ElementTest, MaxFacesOneSwapsOneFaceAndConcealsTheOther) {
  const TestFrame frame = two_faces(GST_VIDEO_FORMAT_RGB);
  Harness h({{"max-faces", "1"}, {"conceal", "pixelate"}});
  h.set_caps(frame.info);
  FrameMessage m;
  const std::vector<guint8> out = h.process_bytes(frame, &m);
  ASSERT_EQ(m.faces.size(), 2u);
  const int swapped = std::count_if(m.faces.begin(), m.faces.end(), [](const FaceMessage& f) { return f.swapped; });
  const int concealed = std::count_if(m.faces.begin(), m.faces.end(), [](const FaceMessage& f) { return f.concealed; });
  EXPECT_EQ(swapped, 1);
  EXPECT_EQ(concealed, 1);
  for (const FaceMessage& f : m.faces)
    if (f.concealed) {
      EXPECT_EQ(f.id, 0) << "a face beyond max-faces has no track";
      EXPECT_FALSE(f.tracked);
    }
  // Both faces' regions changed, nothing else did.
  for (const aam::Shape& face : frame.faces) {
    TestFrame one = frame;
    one.face = face;
    const cv::Rect box = one.face_box(0.1);
    EXPECT_GT(compare_bytes(frame, out, box).colour_inside, 500) << "face at x " << box.x;
  }
  TestFrame left = frame, right = frame;
  left.face = frame.faces[0];
  right.face = frame.faces[1];
  const cv::Rect both = left.face_box(0.8) | right.face_box(0.8);
  EXPECT_EQ(compare_bytes(frame, out, both).colour_outside, 0);
}

TEST_F(ElementTest, BackgroundDetectionFindsTheFacesWithoutHoldingAFrame) {
  const TestFrame frame = two_faces();
  Harness h(Properties{{"detection", "background"}});
  h.set_caps(frame.info);
  // The first frame goes through before any detection has finished.
  FrameMessage first;
  h.process_bytes(frame, &first);
  EXPECT_FALSE(first.tracked) << "nothing is known before the first detection";
  // Frames keep coming; the faces are found once the detection is done.
  // Bounded by a generous time rather than a number of frames (which would
  // bound how long the detector may take against how quickly frames go
  // through): a detector that never answers fails the test.
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  bool found = false;
  FrameMessage m;
  while (!found && std::chrono::steady_clock::now() < until) {
    h.process_bytes(frame, &m);
    found = m.faces.size() == 2 && m.faces[0].swapped && m.faces[1].swapped;
  }
  EXPECT_TRUE(found) << "the background detection never delivered";
  EXPECT_EQ(m.faces.size(), 2u);
}

TEST_F(ElementTest, DetectionFollowsWhetherTheSourceIsLive) {
  const TestFrame frame = two_faces();
  // GstHarness answers the latency query as a live source does: with
  // detection=auto the first frame passes before the detection is done.
  Harness live(Properties{{"detection", "auto"}});
  live.set_caps(frame.info);
  FrameMessage m;
  live.process_bytes(frame, &m);
  EXPECT_TRUE(m.faces.empty()) << "live: detection in the background";
  // detection=synchronous: the first frame already has its faces swapped
  // (a file is not live, so auto gives this there; tests/gst/test_launch.sh).
  Harness offline(Properties{{"detection", "synchronous"}});
  offline.set_caps(frame.info);
  offline.process_bytes(frame, &m);
  ASSERT_EQ(m.faces.size(), 2u);
  EXPECT_TRUE(m.faces[0].swapped && m.faces[1].swapped);
}
