#include "render.h"

#include <opencv2/imgproc.hpp>

#include "aam/warp.h"

namespace aam {

cv::Mat render_instance(const Model& model, const Shape& reference_shape, const Eigen::VectorXf& texture,
                        double zoom, const cv::Scalar& background) {
  const TextureFrame& tf = *model.texture_frame;
  cv::Mat out(static_cast<int>(tf.height() * zoom), static_cast<int>(tf.width() * zoom), CV_8UC3, background);
  Shape placed = reference_shape * (tf.scale() * zoom);
  placed.rowwise() += (tf.origin() * zoom).transpose();
  render_texture(tf, texture.data(), placed, out, PixelLayout::bgr());
  return out;
}

cv::Mat hconcat_images(const std::vector<cv::Mat>& images, int gap) {
  int height = 0, width = 0;
  for (const auto& im : images) height = std::max(height, im.rows), width += im.cols + gap;
  cv::Mat out(height, std::max(0, width - gap), CV_8UC3, cv::Scalar(255, 255, 255));
  int x = 0;
  for (const auto& im : images) {
    cv::Mat bgr = im;
    if (im.channels() == 1) cv::cvtColor(im, bgr, cv::COLOR_GRAY2BGR);
    bgr.copyTo(out(cv::Rect(x, 0, im.cols, im.rows)));
    x += im.cols + gap;
  }
  return out;
}

void put_caption(cv::Mat& image, const std::string& text) {
  const double scale = std::max(0.35, image.cols / 700.0);
  const cv::Point at(4, static_cast<int>(16 * scale + 4));
  cv::putText(image, text, at, cv::FONT_HERSHEY_SIMPLEX, scale, cv::Scalar(0, 0, 0), 3, cv::LINE_AA);
  cv::putText(image, text, at, cv::FONT_HERSHEY_SIMPLEX, scale, cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
}

}  // namespace aam
