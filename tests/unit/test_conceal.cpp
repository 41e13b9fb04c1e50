// Concealing a face that is not swapped: only the colour bytes of the grown
// face region change, alpha and padding never do, and what is left of the
// face is too coarse to recognise.
#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include "aam/conceal.h"
#include "test_support.h"

using namespace aam;

namespace {

// Detail left in an image: mean absolute Laplacian.
double detail(const cv::Mat& bgr) {
  cv::Mat grey, lap;
  cv::cvtColor(bgr, grey, cv::COLOR_BGR2GRAY);
  cv::Laplacian(grey, lap, CV_32F);
  return cv::mean(cv::abs(lap))[0];
}

// The colour layout of detailed_xrgb_frame: colour in bytes 1-3.
const PixelLayout xrgb{4, 1, 2, 3};

// A 320 x 240 xRGB frame with fine detail everywhere, as a face at close
// range has (a synthetic texture and noise, from `seed`), and its x byte 0
// set to a marker, 0x5a, that no write may touch.
cv::Mat detailed_xrgb_frame(int seed) {
  cv::Mat bgr = testing_support::synthetic_texture_image(320, 240, seed), noise(240, 320, CV_8UC3);
  cv::randu(noise, cv::Scalar::all(0), cv::Scalar::all(60));
  bgr += noise;
  cv::Mat frame(240, 320, CV_8UC4, cv::Scalar(0x5a, 0, 0, 0));
  const int to_xrgb[] = {2, 1, 1, 2, 0, 3};
  cv::mixChannels(&bgr, 1, &frame, 1, to_xrgb, 3);
  return frame;
}

}  // namespace

TEST(Conceal, ModesByName) {
  EXPECT_EQ(conceal_mode_of("none"), ConcealMode::None);
  EXPECT_EQ(conceal_mode_of("blur"), ConcealMode::Blur);
  EXPECT_EQ(conceal_mode_of("pixelate"), ConcealMode::Pixelate);
  EXPECT_STREQ(conceal_name(ConcealMode::Pixelate), "pixelate");
  try {
    conceal_mode_of("smudge");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("smudge"), std::string::npos);
  }
}

TEST(Conceal, AreaCoversTheForeheadAndStaysInTheFrame) {
  const cv::Rect face(100, 100, 80, 100);
  const cv::Rect a = conceal_area(face, {640, 480});
  EXPECT_LE(a.x, 80);
  EXPECT_GE(a.x + a.width, 200);
  EXPECT_LE(a.y, 50) << "the forehead above the brows";
  EXPECT_GE(a.y + a.height, 225);
  const cv::Rect edge = conceal_area(cv::Rect(600, 440, 80, 100), {640, 480});
  EXPECT_EQ(edge & cv::Rect(0, 0, 640, 480), edge);
  EXPECT_TRUE(conceal_area(cv::Rect(), {640, 480}).empty());
  EXPECT_TRUE(conceal_area(cv::Rect(700, 500, 50, 50), {640, 480}).empty());
}

TEST(Conceal, AFaceCutByTheFrameEdgeIsHiddenFurtherAlongAndPastIt) {
  // A detector box at the edge shows only the visible part of a face: the
  // head below and beside it is larger than the box says (a man cut off at
  // the right of a held-back HELEN photo kept his beard bare).
  const cv::Size frame(1024, 1023);
  const cv::Rect inside(500, 18, 255, 255), at_right(768, 18, 255, 255);
  const cv::Rect a = conceal_area(inside, frame), b = conceal_area(at_right, frame);
  EXPECT_EQ(a.br().y, 337) << "a box off the edges keeps its area (1.25 of its height down)";
  EXPECT_GE(b.br().y, 18 + 1.6 * 255) << "the chin and beard below a cut face";
  EXPECT_EQ(b.br().x, frame.width);
  EXPECT_GE(b.x, at_right.x - 0.4 * at_right.width) << "grown past the edge, not much into the frame";
  // Cut at the top: a forehead above the frame, a face wider than its box.
  const cv::Rect at_top(400, 0, 200, 150);
  const cv::Rect c = conceal_area(at_top, frame);
  EXPECT_EQ(c.y, 0);
  EXPECT_LT(c.x, 400 - 0.25 * 200 - 40);
  EXPECT_GT(c.br().x, 600 + 0.25 * 200 + 40);
  EXPECT_GE(c.br().y, 150 + 0.375 * 150) << "below the chin, a quarter of the whole face";
  // In a corner both ways, and still inside the frame.
  const cv::Rect d = conceal_area(cv::Rect(0, 0, 100, 100), frame);
  EXPECT_EQ(d & cv::Rect(cv::Point(), frame), d);
  EXPECT_GE(d.br().x, 100 + 0.25 * 150);
  EXPECT_GE(d.br().y, 100 + 0.25 * 150);
}

TEST(Conceal, WritesOnlyTheColourBytesOfTheAreaAndLeavesNoDetail) {
  const cv::Mat frame = detailed_xrgb_frame(9);
  const cv::Rect face(120, 90, 64, 80);
  for (ConcealMode mode : {ConcealMode::Blur, ConcealMode::Pixelate}) {
    SCOPED_TRACE(conceal_name(mode));
    cv::Mat out = frame.clone();
    Concealer concealer;
    const cv::Rect area = concealer.conceal(out, xrgb, face, mode);
    EXPECT_EQ(area, conceal_area(face, frame.size()));
    int outside_changed = 0, x_changed = 0;
    for (int y = 0; y < out.rows; ++y)
      for (int x = 0; x < out.cols; ++x) {
        const cv::Vec4b a = frame.at<cv::Vec4b>(y, x), b = out.at<cv::Vec4b>(y, x);
        x_changed += a[0] != b[0];
        if (!area.contains(cv::Point(x, y))) outside_changed += a != b;
      }
    EXPECT_EQ(outside_changed, 0);
    EXPECT_EQ(x_changed, 0) << "the x byte is never written";
    cv::Mat before(area.size(), CV_8UC3), after(area.size(), CV_8UC3);
    const int from_xrgb[] = {3, 0, 2, 1, 1, 2};
    cv::Mat in_roi = frame(area), out_roi = out(area);
    cv::mixChannels(&in_roi, 1, &before, 1, from_xrgb, 3);
    cv::mixChannels(&out_roi, 1, &after, 1, from_xrgb, 3);
    if (mode == ConcealMode::Blur) {
      EXPECT_LT(detail(after), 0.15 * detail(before));
    }
    // The mean colour stays (the head still reads as a head of that tone).
    const cv::Scalar ma = cv::mean(before), mb = cv::mean(after);
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(ma[c], mb[c], 6.0);
  }
  // Pixelated: blocks of about an eighth of the face.
  cv::Mat out = frame.clone();
  Concealer().conceal(out, xrgb, face, ConcealMode::Pixelate);
  const cv::Rect area = conceal_area(face, frame.size());
  int runs = 0;
  for (int x = area.x + 1; x < area.x + area.width; ++x)
    runs += out.at<cv::Vec4b>(area.y + area.height / 2, x) != out.at<cv::Vec4b>(area.y + area.height / 2, x - 1);
  EXPECT_LE(runs, 16);
  EXPECT_GE(runs, 6);
  // Nothing to do: no change at all.
  cv::Mat untouched = frame.clone();
  EXPECT_TRUE(Concealer().conceal(untouched, xrgb, face, ConcealMode::None).empty());
  EXPECT_EQ(cv::norm(untouched, frame, cv::NORM_INF), 0.0);
}

// Around a face that is about to be swapped: the head is hidden in an oval
// around it, the face inside its landmarks' outline is kept for the pasted
// face to cover, and nothing outside the oval or in the x byte changes.
TEST(Conceal, AroundASwappedFaceHidesTheHeadAndKeepsTheFace) {
  const cv::Mat frame = detailed_xrgb_frame(5);
  // A face's landmarks: an oval outline from brows to chin, and points inside.
  const cv::Rect face(130, 100, 60, 80);
  std::vector<cv::Point2f> landmarks;
  for (int i = 0; i < 24; ++i) {
    const double t = 2 * M_PI * i / 24;
    landmarks.emplace_back(static_cast<float>(160 + 30 * std::cos(t)), static_cast<float>(140 + 40 * std::sin(t)));
  }
  landmarks.emplace_back(150.f, 130.f);
  landmarks.emplace_back(170.f, 150.f);
  for (ConcealMode mode : {ConcealMode::Blur, ConcealMode::Pixelate}) {
    SCOPED_TRACE(conceal_name(mode));
    cv::Mat out = frame.clone();
    ImageView view = ImageView::packed(out, xrgb);
    Concealer concealer;
    const cv::Rect area = concealer.conceal_around(view, face, landmarks, mode);
    ASSERT_FALSE(area.empty());
    EXPECT_LE(area.y, face.y - face.height / 2) << "up over the crown";
    EXPECT_LE(area.x, face.x - face.width / 4) << "out over the ears";
    int outside_changed = 0, x_changed = 0, middle_changed = 0;
    for (int y = 0; y < out.rows; ++y)
      for (int x = 0; x < out.cols; ++x) {
        const cv::Vec4b a = frame.at<cv::Vec4b>(y, x), b = out.at<cv::Vec4b>(y, x);
        x_changed += a[0] != b[0];
        if (!area.contains(cv::Point(x, y))) outside_changed += a != b;
        // The middle of the face, well inside the outline.
        if (std::hypot((x - 160) / 30.0, (y - 140) / 40.0) < 0.6) middle_changed += a != b;
      }
    EXPECT_EQ(outside_changed, 0);
    EXPECT_EQ(x_changed, 0) << "the x byte is never written";
    EXPECT_EQ(middle_changed, 0) << "the face itself is left for the pasted one";
    // The forehead and hair above the brows, and the cheek and ear beside
    // the outline, keep little of their detail.
    for (const cv::Rect& ring : {cv::Rect(145, 62, 30, 24), cv::Rect(118, 125, 12, 30)}) {
      cv::Mat before, after;
      cv::cvtColor(frame(ring), before, cv::COLOR_BGRA2BGR);
      cv::cvtColor(out(ring), after, cv::COLOR_BGRA2BGR);
      EXPECT_LT(detail(after), 0.4 * detail(before)) << ring;
    }
    // The area's corners lie outside the oval: left as they were.
    EXPECT_EQ(frame.at<cv::Vec4b>(area.y, area.x), out.at<cv::Vec4b>(area.y, area.x));
    EXPECT_EQ(frame.at<cv::Vec4b>(area.br().y - 1, area.br().x - 1), out.at<cv::Vec4b>(area.br().y - 1, area.br().x - 1));
  }
  // Nothing to do: no change at all.
  cv::Mat untouched = frame.clone();
  ImageView view = ImageView::packed(untouched, xrgb);
  EXPECT_TRUE(Concealer().conceal_around(view, face, landmarks, ConcealMode::None).empty());
  EXPECT_TRUE(Concealer().conceal_around(view, face, {}, ConcealMode::Blur).empty());
  EXPECT_EQ(cv::norm(untouched, frame, cv::NORM_INF), 0.0);
}

// A pasted face narrower than the person's (the target's face placed on a
// wide head): the cheek between its outline and the person's is hidden as
// well, and the middle that both cover is kept.
TEST(Conceal, AroundASwappedFaceHidesTheCheekThePastedFaceDoesNotCover) {
  const cv::Mat frame = detailed_xrgb_frame(5);
  const cv::Rect face(130, 100, 60, 80);
  std::vector<cv::Point2f> landmarks, covered;
  for (int i = 0; i < 24; ++i) {
    const double t = 2 * M_PI * i / 24;
    landmarks.emplace_back(static_cast<float>(160 + 30 * std::cos(t)), static_cast<float>(140 + 40 * std::sin(t)));
    // Covered: the left half as wide as the face, the right half half as wide.
    const double across = std::cos(t) > 0 ? 15 : 30;
    covered.emplace_back(static_cast<float>(160 + across * std::cos(t)), static_cast<float>(140 + 40 * std::sin(t)));
  }
  const cv::Rect right_cheek(176, 130, 5, 20), left_cheek(139, 130, 5, 20), middle(152, 130, 8, 20);
  const auto changed = [&](const cv::Mat& out, const cv::Rect& r) {
    cv::Mat a, b;
    cv::cvtColor(frame(r), a, cv::COLOR_BGRA2BGR);
    cv::cvtColor(out(r), b, cv::COLOR_BGRA2BGR);
    return cv::norm(a, b, cv::NORM_INF);
  };
  cv::Mat landmarks_only = frame.clone(), both = frame.clone();
  ImageView view_landmarks = ImageView::packed(landmarks_only, xrgb), view_both = ImageView::packed(both, xrgb);
  ASSERT_FALSE(Concealer().conceal_around(view_landmarks, face, landmarks, ConcealMode::Blur).empty());
  ASSERT_FALSE(Concealer().conceal_around(view_both, face, landmarks, ConcealMode::Blur, covered).empty());
  EXPECT_LE(changed(landmarks_only, right_cheek), 2.0) << "without the covered outline the cheek is kept";
  EXPECT_GT(changed(both, right_cheek), 0.0) << "the cheek the pasted face leaves is hidden";
  cv::Mat before, after;
  cv::cvtColor(frame(right_cheek), before, cv::COLOR_BGRA2BGR);
  cv::cvtColor(both(right_cheek), after, cv::COLOR_BGRA2BGR);
  EXPECT_LT(detail(after), 0.5 * detail(before));
  // Where the two outlines agree, the same as without.
  EXPECT_EQ(cv::norm(both(left_cheek), landmarks_only(left_cheek), cv::NORM_INF), 0.0);
  EXPECT_EQ(changed(both, middle), 0.0);
}
