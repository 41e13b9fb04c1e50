#include "frames.h"

#include <cstdio>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <stdexcept>

#include "aam/dataset.h"
#include "cli.h"

namespace aamtool {

FrameSource::FrameSource(const std::string& path, int first, int last) : first_(first), last_(last) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) {
    images_ = aam::list_images(path);
    const int n = static_cast<int>(images_.size());
    const int a = std::min(first, n), b = last < 0 ? n : std::min(last, n);
    images_ = std::vector<std::string>(images_.begin() + a, images_.begin() + std::max(a, b));
    if (images_.empty()) throw std::runtime_error(path + ": no images (.jpg, .png, ...) to read" +
                                                  (first > 0 || last >= 0 ? " in the given range" : ""));
    size_ = static_cast<int>(images_.size());
    return;
  }
  if (!std::filesystem::exists(path, ec)) throw std::runtime_error(path + ": no such file or folder");
  is_video_ = true;
  if (!video_.open(path) || !video_.isOpened()) throw std::runtime_error(path + ": cannot open as a video");
  const double fps = video_.get(cv::CAP_PROP_FPS);
  if (fps > 0 && fps < 1000) fps_ = fps;
  const double count = video_.get(cv::CAP_PROP_FRAME_COUNT);
  if (count > 0) {
    const int n = static_cast<int>(count);
    size_ = std::max(0, (last < 0 ? n : std::min(last, n)) - std::min(first, n));
  }
}

bool FrameSource::next(cv::Mat& frame, std::string& name) {
  if (!is_video_) {
    if (next_image_ >= images_.size()) return false;
    const std::string& p = images_[next_image_++];
    frame = read_image(p);
    name = aam::file_stem(p);
    return true;
  }
  while (true) {
    if (last_ >= 0 && video_index_ >= last_) return false;
    if (!video_.read(frame) || frame.empty()) {
      if (video_index_ == 0) throw std::runtime_error("the video holds no decodable frame");
      return false;
    }
    const int index = video_index_++;
    if (index < first_) continue;
    char buf[32];
    std::snprintf(buf, sizeof buf, "frame_%06d", index);
    name = buf;
    return true;
  }
}

std::pair<int, int> parse_range(const std::string& option, const std::string& text) {
  const auto colon = text.find(':');
  auto number = [&](const std::string& s, int fallback) {
    if (s.empty()) return fallback;
    char* end = nullptr;
    const long v = std::strtol(s.c_str(), &end, 10);
    if (*end != '\0' || v < 0 || v > 100000000)
      throw UsageError("--" + option + " must look like A:B with whole numbers (got '" + text + "')");
    return static_cast<int>(v);
  };
  if (colon == std::string::npos) throw UsageError("--" + option + " must look like A:B (got '" + text + "')");
  const int a = number(text.substr(0, colon), 0), b = number(text.substr(colon + 1), -1);
  if (b >= 0 && a >= b) throw UsageError("--" + option + " " + text + " is empty");
  return {a, b};
}

std::pair<int, int> frame_range(const CommandLine& cl) {
  return cl.has("range") ? parse_range("range", cl.get("range")) : std::make_pair(0, -1);
}

cv::Mat read_image(const std::string& path, int flags) {
  cv::Mat image = cv::imread(path, flags);
  if (image.empty()) throw std::runtime_error(path + ": cannot read image");
  return image;
}

void write_image(const std::string& path, const cv::Mat& image) {
  const std::string ext = std::filesystem::path(path).extension().string();
  std::vector<int> params;
  if (ext == ".jpg" || ext == ".jpeg") params = {cv::IMWRITE_JPEG_QUALITY, 90};
  if (!cv::imwrite(path, image, params)) throw std::runtime_error(path + ": cannot write image");
}

void make_folder(const std::string& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (!std::filesystem::is_directory(dir)) throw std::runtime_error(dir + ": cannot create folder");
}

}  // namespace aamtool
