// Finding annotated images on disk.
#pragma once

#include <string>
#include <vector>

namespace aam {

struct LandmarkScheme;

struct AnnotatedImage {
  std::string image;       // path of the image
  std::string annotation;  // path of its landmark file
};

struct DatasetListing {
  std::vector<AnnotatedImage> annotated;  // sorted by image name
  std::vector<std::string> unannotated;   // images with no landmark file
};

// Image files (.jpg, .jpeg, .png, .ppm, .pgm, .bmp, .tif, .tiff) directly in
// `dir`, sorted by name. Throws std::runtime_error if `dir` is not a folder.
std::vector<std::string> list_images(const std::string& dir);

// Images of `images_dir` matched by file stem to a landmark file (.pts or
// .asf) in `annotations_dir`, or beside the image when that is empty.
DatasetListing list_dataset(const std::string& images_dir, const std::string& annotations_dir);

std::string file_stem(const std::string& path);

}  // namespace aam
