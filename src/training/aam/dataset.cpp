#include "aam/dataset.h"

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <stdexcept>

namespace fs = std::filesystem;

namespace aam {
namespace {

bool is_image(const fs::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  for (const char* e : {".jpg", ".jpeg", ".png", ".ppm", ".pgm", ".bmp", ".tif", ".tiff"})
    if (ext == e) return true;
  return false;
}

}  // namespace

std::string file_stem(const std::string& path) { return fs::path(path).stem().string(); }

std::vector<std::string> list_images(const std::string& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw std::runtime_error(dir + ": not a folder");
  std::vector<std::string> out;
  for (const auto& entry : fs::directory_iterator(dir, ec))
    if (entry.is_regular_file() && is_image(entry.path())) out.push_back(entry.path().string());
  if (ec) throw std::runtime_error(dir + ": " + ec.message());
  std::sort(out.begin(), out.end());
  return out;
}

DatasetListing list_dataset(const std::string& images_dir, const std::string& annotations_dir) {
  if (!annotations_dir.empty()) {
    std::error_code ec;
    if (!fs::is_directory(annotations_dir, ec)) throw std::runtime_error(annotations_dir + ": not a folder");
  }
  DatasetListing listing;
  for (const auto& image : list_images(images_dir)) {
    const fs::path dir = annotations_dir.empty() ? fs::path(image).parent_path() : fs::path(annotations_dir);
    const std::string stem = file_stem(image);
    std::string found;
    for (const char* ext : {".pts", ".asf"}) {
      const fs::path candidate = dir / (stem + ext);
      std::error_code ec;
      if (fs::is_regular_file(candidate, ec)) {
        found = candidate.string();
        break;
      }
    }
    if (found.empty())
      listing.unannotated.push_back(image);
    else
      listing.annotated.push_back({image, found});
  }
  return listing;
}

}  // namespace aam
