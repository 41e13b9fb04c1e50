// Frames from a video file or a folder of images, for the aamtool commands.
#pragma once

#include <memory>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>
#include <string>
#include <vector>

namespace aamtool {

class CommandLine;

class FrameSource {
 public:
  // A folder (images sorted by name, optionally only [first, last)) or a video
  // file. Throws std::runtime_error when it cannot be opened or is empty.
  explicit FrameSource(const std::string& path, int first = 0, int last = -1);

  // The next frame (BGR) and its name: the image stem, or frame_NNNNNN for a
  // video (0-based decode order). False at the end.
  bool next(cv::Mat& frame, std::string& name);
  // Frames in all, when known (-1 for a video whose length is unknown).
  int size() const { return size_; }
  double fps() const { return fps_; }

 private:
  bool is_video_ = false;
  std::vector<std::string> images_;
  size_t next_image_ = 0;
  cv::VideoCapture video_;
  int video_index_ = 0, first_ = 0, last_ = -1, size_ = -1;
  double fps_ = 25;
};

// "A:B" → [A, B); either end may be left out. Throws UsageError.
std::pair<int, int> parse_range(const std::string& option, const std::string& text);
// The command's --range, or every frame.
std::pair<int, int> frame_range(const CommandLine& cl);

// cv::imread that throws "PATH: cannot read image".
cv::Mat read_image(const std::string& path, int flags = cv::IMREAD_COLOR);
// cv::imwrite (JPEG at quality 90) that throws "PATH: cannot write image".
void write_image(const std::string& path, const cv::Mat& image);
// Creates the folder and its parents; throws "DIR: cannot create folder".
void make_folder(const std::string& dir);

}  // namespace aamtool
