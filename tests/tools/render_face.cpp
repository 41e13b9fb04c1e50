// Writes an image with a model's mean face drawn in it: a face that the
// generic model finds, for the tests and examples that need a picture file.
//
//   render_face OUT.png [MODEL [WIDTH HEIGHT [SCALE]]]
//
// MODEL defaults to the generic model of AAMFACESWAP_MODEL_DIR, the size to
// 640 × 480 and the pose scale to 90 (a face about 215 px wide); a scale of 0
// draws no face (a frame of plain background).
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include "aam/fitter.h"
#include "aam/model_io.h"
#include "aam/warp.h"
#include "test_support.h"

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s OUT.png [MODEL [WIDTH HEIGHT [SCALE]]]\n", argv[0]);
    return 2;
  }
  try {
    const std::string model_file = argc > 2 ? argv[2] : testing_support::shipped_model_path("generic-ibug68.aam");
    const int width = argc > 4 ? std::atoi(argv[3]) : 640, height = argc > 4 ? std::atoi(argv[4]) : 480;
    const double scale = argc > 5 ? std::atof(argv[5]) : 90;
    const aam::Model m = aam::load_model(model_file);
    cv::Mat frame(height, width, CV_8UC3, cv::Scalar(90, 120, 150));
    aam::FitState s;
    s.pose.scale = scale;
    s.pose.translation << width / 2.0, height / 2.0;
    s.params = Eigen::VectorXd::Zero(m.shape.modes());
    if (scale > 0)
      aam::render_texture(*m.texture_frame, m.texture.mean.data(), aam::shape_in_image(m, s), frame,
                          aam::PixelLayout::bgr());
    if (!cv::imwrite(argv[1], frame)) {
      std::fprintf(stderr, "%s: cannot write\n", argv[1]);
      return 1;
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 1;
  }
  return 0;
}
