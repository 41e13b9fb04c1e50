#include "test_support.h"

#include <cmath>
#include <fstream>
#include <iostream>
#include <map>
#include <mutex>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <unistd.h>

#include "aam/detector.h"
#include "aam/landmark_io.h"
#include "aam/model_io.h"

namespace testing_support {

TempDir::TempDir() {
  static int counter = 0;
  path_ = fs::temp_directory_path() /
          ("aamtest-" + std::to_string(::getpid()) + "-" + std::to_string(counter++) + "-" +
           std::to_string(std::random_device{}()));
  fs::create_directories(path_);
}

TempDir::~TempDir() {
  std::error_code ec;
  fs::remove_all(path_, ec);
}

long peak_memory_kb() {
  std::ifstream status("/proc/self/status");
  for (std::string line; std::getline(status, line);)
    if (line.rfind("VmHWM:", 0) == 0) return std::atol(line.c_str() + 6);
  return -1;
}

void reset_peak_memory() { std::ofstream("/proc/self/clear_refs") << "5"; }

std::string shared_data_dir() {
  const char* env = std::getenv("AAM_SHARED_DATA");
  if (!env || !*env) return "";
  std::error_code ec;
  return fs::is_directory(env, ec) ? std::string(env) : std::string();
}

std::string require_shared_data(const std::vector<std::string>& subfolders) {
  const std::string dir = shared_data_dir();
  const char* env = std::getenv("AAM_SHARED_DATA");
  if (dir.empty()) {
    std::cout << "SKIP: the shared face data is not here (" << (env ? env : "AAM_SHARED_DATA unset")
              << "); these tests need ../shared/data beside the source tree\n";
    std::exit(77);
  }
  for (const auto& sub : subfolders) {
    std::error_code ec;
    if (!fs::is_directory(fs::path(dir) / sub, ec)) {
      std::cout << "SKIP: " << (fs::path(dir) / sub).string() << " is missing from the shared data\n";
      std::exit(77);
    }
  }
  return dir;
}

std::string detector_network_path(std::string* why) {
  try {
    return aam::find_detector_file(aam::kCnnDetector);
  } catch (const aam::DetectorUnavailable& e) {
    if (why) *why = e.what();
    return "";
  }
}

std::string require_detector_network() {
  std::string why;
  const std::string path = detector_network_path(&why);
  if (path.empty()) {
    std::cout << "SKIP: " << why << "\n";
    std::exit(77);
  }
  return path;
}

aam::Similarity2 similarity(double scale, double angle, double tx, double ty) {
  aam::Similarity2 t;
  t.scale = scale;
  t.rotation << std::cos(angle), -std::sin(angle), std::sin(angle), std::cos(angle);
  t.translation << tx, ty;
  return t;
}

std::string shipped_model_path(const std::string& file) {
  const char* dir = std::getenv("AAMFACESWAP_MODEL_DIR");
  return std::string(dir && *dir ? dir : "models") + "/" + file;
}

std::shared_ptr<const aam::Model> shipped_model(const std::string& file) {
  static std::mutex mutex;
  static std::map<std::string, std::shared_ptr<const aam::Model>> loaded;
  std::lock_guard<std::mutex> lock(mutex);
  auto& m = loaded[file];
  if (!m) m = std::make_shared<const aam::Model>(aam::load_model(shipped_model_path(file)));
  return m;
}

namespace {

void ellipse_points(aam::Shape& s, int first, int count, double cx, double cy, double rx, double ry) {
  for (int k = 0; k < count; ++k) {
    const double t = M_PI + 2 * M_PI * k / count;
    s(first + k, 0) = cx + rx * std::cos(t);
    s(first + k, 1) = cy + ry * std::sin(t);
  }
}

std::vector<cv::Point> polygon(const aam::Shape& s, const std::vector<int>& idx) {
  std::vector<cv::Point> p;
  for (int i : idx) p.emplace_back(cvRound(s(i, 0)), cvRound(s(i, 1)));
  return p;
}

std::vector<int> iota(int a, int b) {
  std::vector<int> v;
  for (int i = a; i <= b; ++i) v.push_back(i);
  return v;
}

}  // namespace

aam::Shape synthetic_ibug68_shape() {
  aam::Shape s(68, 2);
  for (int i = 0; i <= 16; ++i) {
    const double t = M_PI - M_PI * i / 16;
    s(i, 0) = 50 * std::cos(t);
    s(i, 1) = -10 + 60 * std::sin(t);
  }
  for (int k = 0; k < 5; ++k) {
    const double u = k / 4.0;
    s(17 + k, 0) = -42 + 30 * u;
    s(17 + k, 1) = -30 - 6 * std::sin(M_PI * (0.3 + 0.6 * u));
    s(22 + k, 0) = 12 + 30 * u;
    s(22 + k, 1) = -30 - 6 * std::sin(M_PI * (0.1 + 0.6 * u));
  }
  for (int k = 0; k < 4; ++k) s(27 + k, 0) = 0, s(27 + k, 1) = -20 + 8.5 * k;
  for (int k = 0; k < 5; ++k) {
    s(31 + k, 0) = -10 + 5 * k;
    s(31 + k, 1) = 10 + 2 * std::cos(M_PI * (k - 2) / 4.0);
  }
  ellipse_points(s, 36, 6, -22, -15, 9, 4);
  ellipse_points(s, 42, 6, 22, -15, 9, 4);
  ellipse_points(s, 48, 12, 0, 28, 20, 9);
  ellipse_points(s, 60, 8, 0, 28, 14, 3);
  return s;
}

cv::Mat synthetic_texture_image(int width, int height, unsigned seed) {
  cv::RNG rng(seed);
  cv::Mat out(height, width, CV_32FC3, cv::Scalar(0.45, 0.55, 0.7));
  for (int cells : {4, 12, 40}) {
    cv::Mat noise(cells, cells, CV_32FC3);
    rng.fill(noise, cv::RNG::NORMAL, cv::Scalar::all(0), cv::Scalar::all(0.12 * 12 / (cells + 8.0)));
    cv::Mat up;
    cv::resize(noise, up, out.size(), 0, 0, cv::INTER_CUBIC);
    out += up;
  }
  cv::Mat bytes;
  out.convertTo(bytes, CV_8UC3, 255);
  return bytes;
}

aam::Model small_model_of(const std::vector<aam::TrainingImage>& images, int modes) {
  aam::TrainingOptions o;
  o.texture_width = 30;
  o.shape_modes = aam::ModeSelection::count(modes);
  o.texture_modes = aam::ModeSelection::count(modes);
  return aam::build_model(aam::scheme_by_name("ibug68"), images, o);
}

std::vector<aam::TrainingImage> write_synthetic_dataset(const fs::path& dir, int count, unsigned seed,
                                                         int image_size) {
  fs::create_directories(dir);
  std::mt19937 gen(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  const aam::Shape base = synthetic_ibug68_shape();
  const aam::LandmarkScheme& scheme = aam::scheme_by_name("ibug68");
  std::vector<aam::TrainingImage> out;
  for (int n = 0; n < count; ++n) {
    aam::Shape s = base;
    // Expression: mouth opening, smile, brow raise, plus a little noise.
    const double open = 6 * uniform(gen), smile = 3 * normal(gen), brow = 3 * normal(gen);
    for (int i : {55, 56, 57, 58, 59, 65, 66, 67}) s(i, 1) += open;
    for (int i : {6, 7, 8, 9, 10}) s(i, 1) += 0.6 * open;
    s(48, 0) -= smile, s(54, 0) += smile, s(48, 1) -= 0.5 * smile, s(54, 1) -= 0.5 * smile;
    for (int i = 17; i <= 26; ++i) s(i, 1) -= brow;
    for (int i = 0; i < 68; ++i) s(i, 0) += 0.4 * normal(gen), s(i, 1) += 0.4 * normal(gen);
    // Pose.
    const double scale = image_size / 200.0 * (0.9 + 0.2 * uniform(gen)), angle = 0.12 * normal(gen);
    const double c = std::cos(angle) * scale, d = std::sin(angle) * scale;
    aam::Shape placed(68, 2);
    for (int i = 0; i < 68; ++i) {
      placed(i, 0) = image_size / 2.0 + 6 * normal(gen) + c * s(i, 0) - d * s(i, 1);
      placed(i, 1) = image_size / 2.0 + 6 * normal(gen) + d * s(i, 0) + c * s(i, 1);
    }
    // Image: textured background, skin, dark eyes and brows, red lips.
    cv::Mat img = synthetic_texture_image(image_size, image_size, seed * 1000 + n);
    const cv::Scalar skin(90 + 40 * uniform(gen), 130 + 40 * uniform(gen), 170 + 50 * uniform(gen));
    std::vector<int> outline = iota(0, 16);
    for (int i = 26; i >= 17; --i) outline.push_back(i);
    cv::Mat face = img.clone();
    cv::fillPoly(face, std::vector<std::vector<cv::Point>>{polygon(placed, outline)}, skin, cv::LINE_AA);
    cv::addWeighted(face, 0.8, img, 0.2, 0, img);
    cv::fillPoly(img, std::vector<std::vector<cv::Point>>{polygon(placed, iota(36, 41)), polygon(placed, iota(42, 47))},
                 cv::Scalar(40, 40, 50), cv::LINE_AA);
    cv::polylines(img, std::vector<std::vector<cv::Point>>{polygon(placed, iota(17, 21)), polygon(placed, iota(22, 26))},
                  false, cv::Scalar(30, 40, 60), std::max(2, image_size / 60), cv::LINE_AA);
    cv::fillPoly(img, std::vector<std::vector<cv::Point>>{polygon(placed, iota(48, 59))}, cv::Scalar(60, 60, 170),
                 cv::LINE_AA);
    cv::fillPoly(img, std::vector<std::vector<cv::Point>>{polygon(placed, iota(60, 67))}, cv::Scalar(30, 20, 40),
                 cv::LINE_AA);
    cv::polylines(img, std::vector<std::vector<cv::Point>>{polygon(placed, iota(27, 30)), polygon(placed, iota(31, 35))},
                  false, cv::Scalar(60, 80, 120), std::max(1, image_size / 100), cv::LINE_AA);
    cv::GaussianBlur(img, img, cv::Size(3, 3), 0.8);

    char name[32];
    std::snprintf(name, sizeof name, "face_%03d", n);
    const std::string image_path = (dir / (std::string(name) + ".png")).string();
    cv::imwrite(image_path, img);
    aam::write_landmarks((dir / (std::string(name) + ".pts")).string(), placed, scheme);
    out.push_back({image_path, placed});
  }
  return out;
}

}  // namespace testing_support
