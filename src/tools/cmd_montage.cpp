// aamtool montage: images side by side in a captioned grid, for figures and
// before/after strips.
#include <cstdio>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "render.h"
#include "cli.h"
#include "commands.h"
#include "frames.h"
#include "pictures.h"

namespace aamtool {
namespace {

// The cell height unless told otherwise (one value for the help and the code).
constexpr int kDefaultCellHeight = 240;

}  // namespace

int cmd_montage(int argc, char** argv) {
  CommandLine cl("montage", "--output FILE [--columns N] [--height PX] [--crop X,Y,W,H] IMAGE[=CAPTION]...",
                 "Arranges images in a grid, each scaled to the same height, with an optional caption per\n"
                 "image (IMAGE=CAPTION) and a title. VIDEO#N stands for frame N (0-based) of a video,\n"
                 "VIDEO#middle for its middle frame.\n"
                 "Used by scripts/make-figures.sh and scripts/run.sh.",
                 {
                     {"output", "FILE", "picture to write (PNG or JPEG)"},
                     {"columns", "N", "images per row (default: all in one row)"},
                     {"height", "PX", "height of every cell (default " + std::to_string(kDefaultCellHeight) + ")"},
                     {"crop", "X,Y,W,H", "crop every image to this rectangle first (fractions of its size)"},
                     {"title", "TEXT", "a line of text above the grid"},
                 });
  if (!cl.parse(argc, argv)) return 0;
  if (cl.positional().empty()) throw UsageError("give at least one image");
  const int height = cl.get_int("height", kDefaultCellHeight, 16, 4096);
  const int columns = cl.get_int("columns", static_cast<int>(cl.positional().size()), 1, 1000);
  double crop[4] = {0, 0, 1, 1};
  if (cl.has("crop")) {
    if (std::sscanf(cl.get("crop").c_str(), "%lf,%lf,%lf,%lf", &crop[0], &crop[1], &crop[2], &crop[3]) != 4 ||
        crop[0] < 0 || crop[1] < 0 || crop[2] <= 0 || crop[3] <= 0 || crop[0] + crop[2] > 1.0001 || crop[1] + crop[3] > 1.0001)
      throw UsageError("--crop must be X,Y,W,H as fractions of the image (got '" + cl.get("crop") + "')");
  }
  std::vector<cv::Mat> cells;
  for (const std::string& arg : cl.positional()) {
    const auto eq = arg.find('=');
    const std::string path = arg.substr(0, eq), caption = eq == std::string::npos ? "" : arg.substr(eq + 1);
    cv::Mat img;
    const auto hash = path.rfind('#');
    const std::string frame_name = hash == std::string::npos ? "" : path.substr(hash + 1);
    const bool middle = frame_name == "middle";
    if (middle || (!frame_name.empty() && frame_name.find_first_not_of("0123456789") == std::string::npos)) {
      const std::string video = path.substr(0, hash);
      cv::VideoCapture capture(video);
      if (!capture.isOpened()) throw std::runtime_error(video + ": cannot open as a video");
      int index = 0;
      if (middle) {
        // Counted by decoding: container frame counts are not always right.
        cv::Mat f;
        int count = 0;
        while (capture.read(f)) ++count;
        if (count == 0) throw std::runtime_error(video + ": holds no frame");
        index = count / 2;
        capture.open(video);
      } else {
        index = std::stoi(frame_name);
      }
      for (int i = 0; i <= index; ++i)
        if (!capture.read(img)) throw std::runtime_error(video + ": has no frame " + std::to_string(index));
    } else {
      img = read_image(path);
    }
    const cv::Rect r(static_cast<int>(crop[0] * img.cols), static_cast<int>(crop[1] * img.rows),
                     std::max(1, static_cast<int>(crop[2] * img.cols)), std::max(1, static_cast<int>(crop[3] * img.rows)));
    img = img(r & cv::Rect(0, 0, img.cols, img.rows)).clone();
    cv::Mat cell;
    cv::resize(img, cell, cv::Size(std::max(1, img.cols * height / img.rows), height), 0, 0, cv::INTER_AREA);
    if (!caption.empty()) aam::put_caption(cell, caption);
    cells.push_back(cell);
  }
  const cv::Mat out = montage_grid(cells, columns, cl.get("title"));
  const std::string output = cl.require("output");
  write_image(output, out);
  std::printf("wrote %s (%dx%d)\n", output.c_str(), out.cols, out.rows);
  return 0;
}

}  // namespace aamtool
