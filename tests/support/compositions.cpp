#include "compositions.h"

#include <algorithm>
#include <cstdio>
#include <map>
#include <memory>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "aam/conceal.h"
#include "aam/face_tracks.h"
#include "aam/landmark_io.h"
#include "aam/scheme.h"

namespace testing_support {
namespace {

using aam::Shape;

struct Picture {
  cv::Mat image;
  Shape landmarks;
};

cv::Mat read(const std::string& path) {
  cv::Mat m = cv::imread(path, cv::IMREAD_COLOR);
  if (m.empty()) throw std::runtime_error(path + ": cannot read image");
  return m;
}

// Frame i of a video sequence of the shared data, with its iBUG landmarks.
class Sequence {
 public:
  Sequence(std::string images, std::string points, std::string prefix, int digits, int count)
      : images_(std::move(images)), points_(std::move(points)), prefix_(std::move(prefix)), digits_(digits),
        count_(count) {}
  Picture at(int i) const {
    char name[64];
    std::snprintf(name, sizeof name, "%s%0*d", prefix_.c_str(), digits_, i % count_);
    return {read(images_ + "/" + name + ".jpg"),
            aam::read_landmarks(points_ + "/" + name + ".pts", aam::scheme_by_name("ibug68"))};
  }

 private:
  std::string images_, points_, prefix_;
  int digits_, count_;
};

Picture still(const std::string& image, const std::string& landmarks, const std::string& scheme) {
  Picture p;
  p.image = read(image);
  p.landmarks = aam::read_landmarks(landmarks, aam::scheme_by_name(scheme), p.image.cols, p.image.rows);
  return p;
}

cv::Rect box_of(const Shape& s) {
  return aam::face_region(s);
}

// Draws `p` scaled to fit `cell` of `canvas` (centred, aspect kept) and
// returns its face.
SceneFace place(const Picture& p, cv::Mat& canvas, const cv::Rect& cell, int person) {
  const double s = std::min(static_cast<double>(cell.width) / p.image.cols, static_cast<double>(cell.height) / p.image.rows);
  const cv::Size size(std::max(1, static_cast<int>(p.image.cols * s)), std::max(1, static_cast<int>(p.image.rows * s)));
  const cv::Point at(cell.x + (cell.width - size.width) / 2, cell.y + (cell.height - size.height) / 2);
  cv::Mat scaled;
  cv::resize(p.image, scaled, size, 0, 0, s < 1 ? cv::INTER_AREA : cv::INTER_LINEAR);
  scaled.copyTo(canvas(cv::Rect(at, size)));
  SceneFace f;
  f.person = person;
  f.landmarks = p.landmarks;
  const double sx = static_cast<double>(size.width) / p.image.cols, sy = static_cast<double>(size.height) / p.image.rows;
  f.landmarks.col(0) = (p.landmarks.col(0).array() + 0.5) * sx - 0.5 + at.x;
  f.landmarks.col(1) = (p.landmarks.col(1).array() + 0.5) * sy - 0.5 + at.y;
  f.box = box_of(f.landmarks);
  return f;
}

// Pastes the face of `p` (its landmarks' region, grown, through an oval
// mask) with its centre at `centre`, scaled by `scale`: a face moving over
// the scene.
SceneFace paste_face(const Picture& p, cv::Mat& canvas, cv::Point2d centre, double scale, int person) {
  const cv::Rect face = box_of(p.landmarks);
  const int grow_x = face.width / 3, grow_y = face.height / 3;
  const cv::Rect crop = cv::Rect(face.x - grow_x, face.y - grow_y, face.width + 2 * grow_x, face.height + 2 * grow_y) &
                        cv::Rect(0, 0, p.image.cols, p.image.rows);
  cv::Mat patch;
  cv::resize(p.image(crop), patch, cv::Size(), scale, scale, cv::INTER_AREA);
  cv::Mat mask(patch.size(), CV_32F, cv::Scalar(0));
  cv::ellipse(mask, cv::Point(patch.cols / 2, patch.rows / 2), cv::Size(patch.cols * 9 / 20, patch.rows * 9 / 20), 0, 0,
              360, cv::Scalar(1), cv::FILLED);
  cv::GaussianBlur(mask, mask, cv::Size(0, 0), std::max(1.0, patch.cols / 30.0));
  const cv::Point origin(static_cast<int>(centre.x - patch.cols / 2.0), static_cast<int>(centre.y - patch.rows / 2.0));
  for (int y = 0; y < patch.rows; ++y) {
    const int cy = origin.y + y;
    if (cy < 0 || cy >= canvas.rows) continue;
    for (int x = 0; x < patch.cols; ++x) {
      const int cx = origin.x + x;
      if (cx < 0 || cx >= canvas.cols) continue;
      const float a = mask.at<float>(y, x);
      cv::Vec3b& dst = canvas.at<cv::Vec3b>(cy, cx);
      const cv::Vec3b src = patch.at<cv::Vec3b>(y, x);
      for (int c = 0; c < 3; ++c) dst[c] = cv::saturate_cast<uchar>(a * src[c] + (1 - a) * dst[c]);
    }
  }
  SceneFace f;
  f.person = person;
  f.landmarks = p.landmarks;
  f.landmarks.col(0) = (p.landmarks.col(0).array() - crop.x + 0.5) * scale - 0.5 + origin.x;
  f.landmarks.col(1) = (p.landmarks.col(1).array() - crop.y + 0.5) * scale - 0.5 + origin.y;
  f.box = box_of(f.landmarks);
  return f;
}

// Marks faces partly covered by a face drawn after them (a tenth of their
// box or more), or partly outside the frame, as not visible: a face in full
// view is what every frame must get right.
void judge_visibility(ComposedFrame& f) {
  const cv::Rect frame(0, 0, f.image.cols, f.image.rows);
  for (size_t i = 0; i < f.faces.size(); ++i) {
    SceneFace& face = f.faces[i];
    const double area = std::max(1, face.box.area());
    if ((face.box & frame).area() < 0.9 * area) face.visible = false;
    for (size_t j = i + 1; j < f.faces.size(); ++j)
      if ((face.box & f.faces[j].box).area() > 0.1 * area) face.visible = false;
  }
}

}  // namespace

std::vector<Composition> multi_face_compositions(const std::string& data) {
  auto webcam = std::make_shared<Sequence>(data + "/webcam_cap12/frames", data + "/webcam_cap12/points_ibug68_dlib",
                                           "cap12_", 6, 1337);
  auto franck = std::make_shared<Sequence>(data + "/fgnet_talking_face/images",
                                           data + "/fgnet_talking_face/points_ibug68_dlib", "franck_", 5, 600);
  const std::string helen = data + "/ibug_300w_helen_testset/", imm = data + "/imm_face_db/";
  auto photo = std::make_shared<Picture>(still(helen + "2968560214_1.jpg", helen + "2968560214_1.pts", "ibug68"));
  auto imm_neutral = std::make_shared<Picture>(still(imm + "07-1m.jpg", imm + "07-1m.asf", "imm58"));
  auto imm_other = std::make_shared<Picture>(still(imm + "22-1f.jpg", imm + "22-1f.asf", "imm58"));
  const cv::Scalar grey(110, 110, 110);
  std::vector<Composition> all;

  all.push_back({"side by side (webcam | Talking Face)", 150, [=](int i) {
                   ComposedFrame f;
                   f.image = cv::Mat(300, 800, CV_8UC3, grey);
                   f.faces.push_back(place(webcam->at(i), f.image, {0, 0, 400, 300}, 1));
                   f.faces.push_back(place(franck->at(2 * i), f.image, {400, 0, 400, 300}, 2));
                   judge_visibility(f);
                   return f;
                 }});
  all.push_back({"2x2 grid (two videos, two photos)", 100, [=](int i) {
                   ComposedFrame f;
                   f.image = cv::Mat(600, 800, CV_8UC3, grey);
                   f.faces.push_back(place(webcam->at(200 + i), f.image, {0, 0, 400, 300}, 1));
                   f.faces.push_back(place(franck->at(300 + i), f.image, {400, 0, 400, 300}, 2));
                   f.faces.push_back(place(*imm_neutral, f.image, {0, 300, 400, 300}, 3));
                   f.faces.push_back(place(*photo, f.image, {400, 300, 400, 300}, 4));
                   judge_visibility(f);
                   return f;
                 }});
  all.push_back({"a face sliding across another", 150, [=](int i) {
                   ComposedFrame f;
                   f.image = cv::Mat(600, 800, CV_8UC3, grey);
                   f.faces.push_back(place(webcam->at(400 + i), f.image, {0, 0, 800, 600}, 1));
                   // From the left edge to the right one, across the webcam face.
                   const double x = -60 + 920.0 * i / 149;
                   f.faces.push_back(paste_face(*imm_other, f.image, {x, 260}, 0.9, 2));
                   judge_visibility(f);
                   return f;
                 }});
  all.push_back({"one leaves and comes back", 150, [=](int i) {
                   ComposedFrame f;
                   f.image = cv::Mat(300, 800, CV_8UC3, grey);
                   f.faces.push_back(place(webcam->at(600 + i), f.image, {0, 0, 400, 300}, 1));
                   if (i < 50 || i >= 100) f.faces.push_back(place(franck->at(i), f.image, {400, 0, 400, 300}, 2));
                   judge_visibility(f);
                   return f;
                 }});
  all.push_back({"a still photo beside a moving person", 120, [=](int i) {
                   ComposedFrame f;
                   f.image = cv::Mat(300, 800, CV_8UC3, grey);
                   f.faces.push_back(place(webcam->at(900 + i), f.image, {0, 0, 400, 300}, 1));
                   f.faces.push_back(place(*photo, f.image, {400, 0, 400, 300}, 2));
                   judge_visibility(f);
                   return f;
                 }});
  return all;
}

CompositionScore score_composition(const Composition& c, aam::FaceSwapper& swapper, const FrameHook& on_frame) {
  CompositionScore score;
  std::map<int, int> last_id_of_person, person_of_id;
  std::map<int, int> last_swapped_frame;
  swapper.reset();
  for (int i = 0; i < c.frames; ++i) {
    ComposedFrame f = c.frame(i);
    const std::vector<aam::FaceReport>& reports = swapper.process(f.image, aam::PixelLayout::bgr());
    const size_t missed_before = score.not_swapped.size();
    for (const SceneFace& face : f.faces) {
      if (!face.visible) continue;
      ++score.visible;
      int swapped_on_it = 0, id = -1;
      bool hidden = false;
      for (const aam::FaceReport& r : reports) {
        if (r.outcome == aam::FaceOutcome::Swapped && aam::same_face(r.region, face.box)) {
          ++swapped_on_it;
          id = r.id;
        }
        if (r.outcome == aam::FaceOutcome::Concealed) {
          const cv::Rect area = aam::conceal_area(r.region, f.image.size());
          if ((area & face.box).area() >= 0.8 * face.box.area()) hidden = true;
        }
      }
      if (swapped_on_it > 0)
        ++score.swapped;
      else
        score.not_swapped.emplace_back(i, face.person);
      if (swapped_on_it > 0 || hidden) ++score.hidden;
      if (swapped_on_it > 1) ++score.pasted_twice;
      if (id < 0) continue;
      auto last = last_id_of_person.find(face.person);
      if (last != last_id_of_person.end() && last->second != id && last_swapped_frame[face.person] == i - 1)
        ++score.id_changes;
      last_id_of_person[face.person] = id;
      last_swapped_frame[face.person] = i;
      auto owner = person_of_id.find(id);
      if (owner != person_of_id.end() && owner->second != face.person) ++score.wrong_person;
      person_of_id[id] = face.person;
    }
    if (on_frame) on_frame(i, f, reports, score.not_swapped.size() > missed_before);
  }
  return score;
}

}  // namespace testing_support
