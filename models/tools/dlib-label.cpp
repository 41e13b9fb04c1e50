// dlib-label: labels images with the iBUG 68 points of dlib's shape predictor
// (Debian libdlib-data): the IMM faces, annotated in another scheme, for
// training the generic model on more people than HELEN alone, or a user's own
// unannotated frames for a model of a new person (docs/training.md). Each
// image's face is found by dlib's HOG detector (as the shared data's dlib
// labels were made). For an image with landmarks of SCHEME beside it, the
// detection holding their centre is used; otherwise the largest detection.
//
//   dlib-label SCHEME IMAGES_DIR OUTPUT_DIR [PREDICTOR]
//
// Writes OUTPUT_DIR/<stem>.pts (1-based, the ibug68 convention) and says
// which images it could not label.
#include <dlib/image_processing.h>
#include <dlib/image_processing/frontal_face_detector.h>
#include <dlib/opencv.h>

#include <cstdio>
#include <exception>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "aam/dataset.h"
#include "aam/landmark_io.h"
#include "aam/scheme.h"

int main(int argc, char** argv) {
  if (argc < 4) {
    std::fprintf(stderr, "usage: dlib-label SCHEME IMAGES_DIR OUTPUT_DIR [PREDICTOR]\n");
    return 2;
  }
  try {
    const aam::LandmarkScheme& scheme = aam::scheme_by_name(argv[1]);
    const std::string predictor = argc > 4 ? argv[4] : "/usr/share/dlib/shape_predictor_68_face_landmarks.dat";
    dlib::frontal_face_detector detector = dlib::get_frontal_face_detector();
    dlib::shape_predictor sp;
    dlib::deserialize(predictor) >> sp;
    int labelled = 0, missed = 0;
    const aam::DatasetListing listing = aam::list_dataset(argv[2], "");
    std::vector<aam::AnnotatedImage> images = listing.annotated;
    for (const auto& path : listing.unannotated) images.push_back({path, ""});
    for (const auto& a : images) {
      const cv::Mat bgr = cv::imread(a.image, cv::IMREAD_COLOR);
      if (bgr.empty()) throw std::runtime_error(a.image + ": cannot read image");
      cv::Mat rgb;
      cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
      dlib::cv_image<dlib::rgb_pixel> image(rgb);
      bool found = false;
      dlib::rectangle box;
      if (!a.annotation.empty()) {
        const aam::Shape own = aam::read_landmarks(a.annotation, scheme, bgr.cols, bgr.rows);
        const dlib::point centre(static_cast<long>(own.col(0).mean()), static_cast<long>(own.col(1).mean()));
        const double width = own.col(0).maxCoeff() - own.col(0).minCoeff();
        for (const auto& r : detector(image))
          if (r.contains(centre) && r.width() > 0.4 * width) box = r, found = true;
      } else {
        for (const auto& r : detector(image))
          if (!found || r.area() > box.area()) box = r, found = true;
      }
      if (!found) {
        std::printf("no face detected in %s\n", a.image.c_str());
        ++missed;
        continue;
      }
      const dlib::full_object_detection parts = sp(image, box);
      aam::Shape out(68, 2);
      for (int i = 0; i < 68; ++i) out(i, 0) = parts.part(i).x(), out(i, 1) = parts.part(i).y();
      aam::write_pts(std::string(argv[3]) + "/" + aam::file_stem(a.image) + ".pts", out, 1.0);
      ++labelled;
    }
    std::printf("labelled %d images, %d without a detected face\n", labelled, missed);
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "dlib-label: %s\n", e.what());
    return 1;
  }
}
