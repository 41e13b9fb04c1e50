#include "aam/model_io.h"

#include <zlib.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <unistd.h>

#include "aam/binary_io.h"
#include "aam/fitter.h"

namespace fs = std::filesystem;

namespace aam {
namespace {

constexpr char kModelMagic[8] = {'A', 'A', 'M', 'M', 'O', 'D', 'E', 'L'};
constexpr char kFrameMagic[8] = {'A', 'A', 'M', 'F', 'R', 'A', 'M', 'E'};
constexpr size_t kHeaderSize = 24;
constexpr size_t kSectionHeaderSize = 16;

// The largest model or frame file read (docs/model-format.md, "Limits"):
// loading takes about twice its size in memory.
constexpr uint64_t kMaxFileBytes = uint64_t(1) << 30;

// A section's payload, inside the bytes of the whole file.
struct Payload {
  const uint8_t* bytes;
  size_t length;
  const uint8_t* data() const { return bytes; }
  size_t size() const { return length; }
};
using Sections = std::map<std::string, Payload>;

uint32_t crc_of(const uint8_t* data, size_t n) {
  return static_cast<uint32_t>(crc32(crc32(0L, Z_NULL, 0), data, static_cast<uInt>(n)));
}

std::vector<uint8_t> container(const char magic[8], const std::vector<std::pair<std::string, ByteWriter>>& sections,
                               uint32_t version = kModelFormatVersion) {
  ByteWriter out;
  out.raw(magic, 8);
  out.u32(version);
  out.u32(static_cast<uint32_t>(sections.size()));
  uint64_t total = kHeaderSize;
  for (const auto& s : sections) total += kSectionHeaderSize + s.second.bytes().size();
  out.u64(total);
  for (const auto& [tag, payload] : sections) {
    out.raw(tag.data(), 4);
    out.u32(crc_of(payload.bytes().data(), payload.bytes().size()));
    out.u64(payload.bytes().size());
    out.raw(payload.bytes().data(), payload.bytes().size());
  }
  return out.bytes();
}

// Checks the 24-byte header of a file of `size` bytes: magic, version, the
// declared size against the real one. Returns the section count.
uint32_t check_header(const uint8_t* header_bytes, uint64_t size, const std::string& name, bool& is_model,
                      uint32_t& format_version) {
  if (size < kHeaderSize) throw ModelFileError(name, "file is too short to be a model (" + std::to_string(size) + " bytes)");
  if (std::memcmp(header_bytes, kModelMagic, 8) == 0)
    is_model = true;
  else if (std::memcmp(header_bytes, kFrameMagic, 8) == 0)
    is_model = false;
  else
    throw ModelFileError(name, "not an aamfaceswap model file (wrong magic)");
  ByteReader header(header_bytes + 8, kHeaderSize - 8);
  const uint32_t version = header.u32();
  format_version = version;
  const uint32_t count = header.u32();
  const uint64_t total = header.u64();
  if (version == 0 || version > kModelFormatVersion)
    throw ModelFileError(name, "unsupported format version " + std::to_string(version) + " (this build reads up to " +
                                   std::to_string(kModelFormatVersion) + ")");
  if (total > size) throw ModelFileError(name, "file is truncated (" + std::to_string(size) + " of " +
                                                   std::to_string(total) + " bytes)");
  if (total < size) throw ModelFileError(name, "file has " + std::to_string(size - total) + " bytes of trailing data");
  if (count > 64) throw ModelFileError(name, "corrupt header (" + std::to_string(count) + " sections)");
  return count;
}

// One entry of the section table at `at` (16 bytes): checks the tag and that
// the payload lies inside a file of `size` bytes.
void check_section_header(const uint8_t* entry, uint64_t at, uint64_t size, const std::string& name,
                          std::string& tag, uint32_t& crc, uint64_t& length) {
  tag.assign(reinterpret_cast<const char*>(entry), 4);
  ByteReader sh(entry + 4, kSectionHeaderSize - 4);
  crc = sh.u32();
  length = sh.u64();
  for (char c : tag)
    if (!std::isalnum(static_cast<unsigned char>(c))) throw ModelFileError(name, "corrupt section table");
  if (length > size - at - kSectionHeaderSize) throw ModelFileError(name, "section " + tag + " runs past the end of the file");
}

// Splits a file into its sections, checking magic, version, size and CRCs.
Sections read_container(const uint8_t* data, size_t size, const std::string& name, bool& is_model,
                        uint32_t& format_version) {
  if (size > kMaxFileBytes)
    throw ModelFileError(name, "file is too large to be a model (" + std::to_string(size) + " bytes, at most " +
                                   std::to_string(kMaxFileBytes) + ")");
  const uint32_t count = check_header(data, size, name, is_model, format_version);
  Sections sections;
  size_t at = kHeaderSize;
  for (uint32_t k = 0; k < count; ++k) {
    if (size - at < kSectionHeaderSize) throw ModelFileError(name, "file is truncated inside section table");
    std::string tag;
    uint32_t crc;
    uint64_t length;
    check_section_header(data + at, at, size, name, tag, crc, length);
    at += kSectionHeaderSize;
    if (crc_of(data + at, length) != crc)
      throw ModelFileError(name, "section " + tag + " is corrupt (checksum mismatch)");
    if (!sections.emplace(tag, Payload{data + at, static_cast<size_t>(length)}).second)
      throw ModelFileError(name, "section " + tag + " appears twice");
    at += length;
  }
  if (at != size) throw ModelFileError(name, "section sizes do not add up to the file size");
  return sections;
}

template <typename M>
void require_finite(const M& m, const std::string& what) {
  if (!m.allFinite()) throw FormatError(what + " holds NaN or infinite values");
}

void write_frame(ByteWriter& w, const ReferenceFrame& f) {
  w.str(f.scheme_name);
  w.matrix(Eigen::MatrixXd(f.reference_shape));
  w.u32(static_cast<uint32_t>(f.triangles.size()));
  for (const auto& t : f.triangles)
    for (int k : t) w.u32(static_cast<uint32_t>(k));
  w.f64(f.texture_width);
  w.f64(f.shape_weight);
  w.u64(f.id());
}

ReferenceFrame read_frame(ByteReader& r) {
  ReferenceFrame f;
  f.scheme_name = r.str(64);
  const LandmarkScheme& scheme = [&]() -> const LandmarkScheme& {
    try {
      return scheme_by_name(f.scheme_name);
    } catch (const std::invalid_argument& e) {
      throw FormatError(e.what());
    }
  }();
  const Eigen::MatrixXd ref = r.matrix<double>();
  if (ref.rows() != scheme.point_count || ref.cols() != 2)
    throw FormatError("reference shape is " + std::to_string(ref.rows()) + "x" + std::to_string(ref.cols()) +
                      ", scheme " + scheme.name + " needs " + std::to_string(scheme.point_count) + "x2");
  require_finite(ref, "reference shape");
  f.reference_shape = ref;
  const uint32_t n_tri = r.u32();
  if (n_tri == 0 || n_tri > 8u * scheme.point_count) throw FormatError("implausible triangle count " + std::to_string(n_tri));
  f.triangles.resize(n_tri);
  for (auto& t : f.triangles)
    for (int& k : t) {
      const uint32_t v = r.u32();
      if (v >= static_cast<uint32_t>(scheme.point_count)) throw FormatError("triangle index " + std::to_string(v) + " out of range");
      k = static_cast<int>(v);
    }
  f.texture_width = r.f64();
  f.shape_weight = r.f64();
  if (!(f.texture_width >= 8 && f.texture_width <= 2048)) throw FormatError("texture width out of range");
  if (!(f.shape_weight > 0) || !std::isfinite(f.shape_weight)) throw FormatError("shape weight is not positive");
  const uint64_t stored_id = r.u64();
  if (stored_id != f.id()) throw FormatError("reference frame id does not match its contents");
  try {
    check_plausible(f);
  } catch (const std::invalid_argument& e) {
    throw FormatError(e.what());
  }
  return f;
}

// Detector calibrations, the end of FITD. Version 1 files hold one
// calibration of a cascade; version 2 a list of any detectors, with the
// settings of the CNN's.
void write_detector_calibrations(ByteWriter& w, const std::vector<DetectorCalibration>& list) {
  w.u32(static_cast<uint32_t>(list.size()));
  for (const DetectorCalibration& d : list) {
    w.str(d.detector);
    w.f64(d.detection_width);
    w.f64(d.scale_factor);
    w.u32(static_cast<uint32_t>(d.min_neighbours));
    w.f64(d.min_face_fraction);
    w.f64(d.score_threshold);
    w.f64(d.overlap_threshold);
    w.u32(static_cast<uint32_t>(d.tiles));
    for (double v : {d.scale_ratio, d.offset_x, d.offset_y, d.scale_sd, d.offset_sd, d.rotation_sd}) w.f64(v);
    w.u32(static_cast<uint32_t>(d.calibration_images));
    w.u32(static_cast<uint32_t>(d.training_images));
  }
}

void check_range(double v, double lo, double hi, const std::string& what);

DetectorCalibration read_detector_calibration(ByteReader& r, uint32_t version) {
  DetectorCalibration d;
  d.detector = r.str(256);
  if (d.detector.empty()) throw FormatError("no face detector named");
  d.detection_width = r.f64();
  check_range(d.detection_width, 32, 4096, "detection width");
  d.scale_factor = r.f64();
  check_range(d.scale_factor, 1.01, 2.0, "detector scale factor");
  d.min_neighbours = static_cast<int>(r.u32());
  if (d.min_neighbours > 100) throw FormatError("detector neighbour count is out of range");
  d.min_face_fraction = r.f64();
  check_range(d.min_face_fraction, 0.001, 1.0, "smallest detected face");
  if (version >= 2) {
    d.score_threshold = r.f64();
    check_range(d.score_threshold, -100, 100, "detector score threshold");
    d.overlap_threshold = r.f64();
    check_range(d.overlap_threshold, 0, 1, "detector overlap threshold");
    const uint32_t tiles = r.u32();
    if (tiles < 1 || tiles > 8) throw FormatError("detector tile count is out of range");
    d.tiles = static_cast<int>(tiles);
  }
  for (double* v : {&d.scale_ratio, &d.offset_x, &d.offset_y, &d.scale_sd, &d.offset_sd, &d.rotation_sd}) {
    *v = r.f64();
    if (!std::isfinite(*v)) throw FormatError("detector calibration holds NaN or infinite values");
  }
  if (!(d.scale_ratio > 0)) throw FormatError("detector calibration scale is not positive");
  d.calibration_images = static_cast<int>(r.u32());
  d.training_images = static_cast<int>(r.u32());
  return d;
}

std::vector<DetectorCalibration> read_detector_calibrations(ByteReader& r, uint32_t version) {
  if (version < 2) return {read_detector_calibration(r, version)};
  const uint32_t n = r.u32();
  if (n == 0 || n > 16) throw FormatError("implausible number of detector calibrations " + std::to_string(n));
  std::vector<DetectorCalibration> list;
  for (uint32_t k = 0; k < n; ++k) {
    list.push_back(read_detector_calibration(r, version));
    for (uint32_t j = 0; j < k; ++j)
      if (list[j].detector == list[k].detector) throw FormatError("two calibrations of " + list[k].detector);
  }
  return list;
}

// The lowest format version that holds `fd`: 3 where a stage's features are
// not grey values, else 2 (so that a file of grey features is the same as
// before version 3 and older builds still read it).
uint32_t version_for(const FittingData& fd) {
  for (const auto& s : fd.stages)
    if (s.features.kind != FeatureKind::Grey) return kModelFormatVersion;
  return kOldestWrittenFormatVersion;
}

void write_fitting(ByteWriter& w, const FittingData& fd, uint32_t version) {
  w.f64(fd.working_face_width);
  w.f64(fd.outline_margin);
  w.f64(fd.shape_limit);
  w.u32(static_cast<uint32_t>(fd.samples_per_image));
  w.f64(fd.training_seconds);
  w.f64(fd.validation_error);
  w.u32(static_cast<uint32_t>(fd.stages.size()));
  for (const auto& s : fd.stages) {
    w.f64(s.feature_width);
    if (version >= 3) {
      w.u32(static_cast<uint32_t>(s.features.kind));
      w.u32(static_cast<uint32_t>(s.features.cell));
      w.u32(static_cast<uint32_t>(s.features.bins));
    }
    w.matrix(s.weights);
  }
  const QualityModel& q = fd.quality;
  w.f64(q.feature_width);
  w.matrix(q.mean);
  w.matrix(q.basis);
  w.f64(q.threshold);
  w.f64(q.good_median);
  w.f64(q.bad_median);
  write_detector_calibrations(w, fd.calibrations);
}

void check_range(double v, double lo, double hi, const std::string& what) {
  if (!(v >= lo && v <= hi)) throw FormatError(what + " is out of range");
}

// Section "lids" (optional: builds without eyelid refinement skip it): the
// sampling layout the regressions were learnt with, then the stages.
void write_eyelids(ByteWriter& w, const EyelidModel& eyelids) {
  using L = EyelidLayout;
  w.f64(L::spacing);
  w.u32(static_cast<uint32_t>(L::normal_samples));
  w.u32(static_cast<uint32_t>(L::lateral_samples));
  w.f64(L::lateral_spread);
  w.f64(L::shrink_unit);
  w.u32(static_cast<uint32_t>(eyelids.stages.size()));
  for (const auto& stage : eyelids.stages) {
    w.f64(stage.range);
    w.matrix(stage.weights);
  }
}

EyelidModel read_eyelids(ByteReader& r) {
  using L = EyelidLayout;
  const double spacing = r.f64();
  const uint32_t normal = r.u32(), lateral = r.u32();
  const double spread = r.f64(), unit = r.f64();
  if (spacing != L::spacing || normal != L::normal_samples || lateral != L::lateral_samples ||
      spread != L::lateral_spread || unit != L::shrink_unit)
    throw FormatError("eyelid features sampled otherwise than this build samples them");
  const uint32_t count = r.u32();
  if (count == 0 || count > 16) throw FormatError(std::to_string(count) + " eyelid stages");
  EyelidModel eyelids;
  for (uint32_t k = 0; k < count; ++k) {
    EyelidModel::Stage stage;
    stage.range = r.f64();
    check_range(stage.range, 0.01, 100, "eyelid stage range");
    stage.weights = r.matrix<float>();
    if (stage.weights.rows() != kEyelidPoints || stage.weights.cols() != L::features + 1)
      throw FormatError("eyelid stage of " + std::to_string(stage.weights.rows()) + "x" +
                        std::to_string(stage.weights.cols()) + " weights");
    if (!stage.weights.allFinite()) throw FormatError("eyelid weights are not finite");
    eyelids.stages.push_back(std::move(stage));
  }
  return eyelids;
}

// Section "eyet" (optional: models without eye textures skip it): per eye,
// its lid and corner points, its region's pixels and weights, its texture at
// the mean opening and per unit of opening, and the opening's range.
void write_eye_textures(ByteWriter& w, const EyeTextures& eyes) {
  w.u32(static_cast<uint32_t>(eyes.eyes.size()));
  for (const EyeTexture& eye : eyes.eyes) {
    w.u32(static_cast<uint32_t>(eye.upper.size()));
    for (size_t k = 0; k < eye.upper.size(); ++k) {
      w.u32(static_cast<uint32_t>(eye.upper[k]));
      w.u32(static_cast<uint32_t>(eye.lower[k]));
    }
    w.u32(static_cast<uint32_t>(eye.corner_a));
    w.u32(static_cast<uint32_t>(eye.corner_b));
    w.u32(static_cast<uint32_t>(eye.pixels.size()));
    for (int p : eye.pixels) w.u32(static_cast<uint32_t>(p));
    w.matrix(eye.weights);
    w.matrix(eye.at_mean);
    w.matrix(eye.per_opening);
    w.f64(eye.mean_opening);
    w.f64(eye.min_opening);
    w.f64(eye.max_opening);
  }
}

EyeTextures read_eye_textures(ByteReader& r, int points, int pixels) {
  EyeTextures eyes;
  const uint32_t count = r.u32();
  if (count == 0 || count > 8) throw FormatError(std::to_string(count) + " eyes");
  for (uint32_t e = 0; e < count; ++e) {
    EyeTexture eye;
    const uint32_t pairs = r.u32();
    if (pairs == 0 || pairs > 16) throw FormatError(std::to_string(pairs) + " lid pairs");
    for (uint32_t k = 0; k < pairs; ++k) {
      eye.upper.push_back(static_cast<int>(r.u32()));
      eye.lower.push_back(static_cast<int>(r.u32()));
    }
    eye.corner_a = static_cast<int>(r.u32());
    eye.corner_b = static_cast<int>(r.u32());
    const uint32_t n = r.u32();
    if (n == 0 || n > static_cast<uint32_t>(pixels)) throw FormatError("an eye of " + std::to_string(n) + " pixels");
    for (uint32_t k = 0; k < n; ++k) eye.pixels.push_back(static_cast<int>(std::min<uint32_t>(r.u32(), 1u << 30)));
    eye.weights = r.vector<float>();
    eye.at_mean = r.vector<float>();
    eye.per_opening = r.vector<float>();
    eye.mean_opening = r.f64();
    eye.min_opening = r.f64();
    eye.max_opening = r.f64();
    eyes.eyes.push_back(std::move(eye));
  }
  const std::string problem = eye_textures_problem(eyes, points, pixels);
  if (!problem.empty()) throw FormatError(problem);
  return eyes;
}

// A feature frame is built before the matrices that use it are checked
// against it: refuse first a frame far larger than the features stored for
// it, so that building costs no more than the file's size warrants.
void check_feature_count(const ReferenceFrame& reference_frame, double width, Eigen::Index features,
                         const std::string& what, const FeatureSpec& spec = FeatureSpec()) {
  check_range(width, 8, 512, "feature frame width");
  const double area = triangulated_area(reference_frame, width);
  // Grey values: one per pixel; gradient histograms: `bins` per cell of
  // cell² pixels.
  double per_pixel = spec.kind == FeatureKind::Gradient ? 0.0 : 1.0;
  if (spec.has_gradient()) per_pixel += static_cast<double>(spec.bins) / (spec.cell * spec.cell);
  const double least = 0.5 * area * per_pixel;
  if (static_cast<double>(features) < least)
    throw FormatError(what + " has " + std::to_string(features) + " features, its frame of width " +
                      std::to_string(width) + " has about " + std::to_string(static_cast<long>(area)) + " pixels");
}

// A stage's feature kind, cell and bins (version 3).
FeatureSpec read_feature_spec(ByteReader& r, const std::string& what) {
  FeatureSpec spec;
  const uint32_t kind = r.u32();
  if (kind > static_cast<uint32_t>(FeatureKind::GreyGradient)) throw FormatError(what + ": unknown feature kind");
  spec.kind = static_cast<FeatureKind>(kind);
  const uint32_t cell = r.u32(), bins = r.u32();
  if (spec.has_gradient()) {
    if (cell < static_cast<uint32_t>(kMinFeatureCell) || cell > static_cast<uint32_t>(kMaxFeatureCell))
      throw FormatError(what + ": gradient cell size out of range");
    if (bins < static_cast<uint32_t>(kMinFeatureBins) || bins > static_cast<uint32_t>(kMaxFeatureBins))
      throw FormatError(what + ": gradient bin count out of range");
    spec.cell = static_cast<int>(cell);
    spec.bins = static_cast<int>(bins);
  }
  return spec;
}

FittingData read_fitting(ByteReader& r, const ReferenceFrame& reference_frame, const LandmarkScheme& scheme,
                         int shape_modes, uint32_t version) {
  FittingData fd;
  fd.working_face_width = r.f64();
  check_range(fd.working_face_width, 8, 1024, "working face width");
  fd.outline_margin = r.f64();
  check_range(fd.outline_margin, 0, 1, "outline margin");
  fd.shape_limit = r.f64();
  check_range(fd.shape_limit, 0.1, 100, "shape limit");
  fd.samples_per_image = static_cast<int>(r.u32());
  fd.training_seconds = r.f64();
  fd.validation_error = r.f64();
  const uint32_t n_stages = r.u32();
  if (n_stages == 0 || n_stages > 64) throw FormatError("implausible number of fitting stages " + std::to_string(n_stages));
  std::map<double, std::unique_ptr<TextureFrame>> frame_of_width;
  auto frame = [&](double width) -> const TextureFrame& {
    check_range(width, 8, 512, "feature frame width");
    auto& f = frame_of_width[width];
    if (!f) {
      try {
        f = make_feature_frame(reference_frame.reference_shape, scheme, width, fd.outline_margin);
      } catch (const std::invalid_argument& e) {
        throw FormatError(e.what());
      }
    }
    return *f;
  };
  auto pixels = [&](double width) { return frame(width).pixel_count(); };
  for (uint32_t k = 0; k < n_stages; ++k) {
    RegressionStage s;
    const std::string what = "fitting stage " + std::to_string(k);
    s.feature_width = r.f64();
    if (version >= 3) s.features = read_feature_spec(r, what);
    s.weights = r.matrix<float>();
    check_feature_count(reference_frame, s.feature_width, std::max<Eigen::Index>(0, s.weights.cols() - 1), what,
                        s.features);
    const int n = feature_count(frame(s.feature_width), s.features);
    if (s.weights.rows() != 4 + shape_modes || s.weights.cols() != n + 1)
      throw FormatError("fitting stage " + std::to_string(k) + " is " + std::to_string(s.weights.rows()) + "x" +
                        std::to_string(s.weights.cols()) + ", expected " + std::to_string(4 + shape_modes) + "x" +
                        std::to_string(n + 1));
    require_finite(s.weights, "fitting stage " + std::to_string(k));
    fd.stages.push_back(std::move(s));
  }
  QualityModel& q = fd.quality;
  q.feature_width = r.f64();
  q.mean = r.vector<float>();
  q.basis = r.matrix<float>();
  check_feature_count(reference_frame, q.feature_width, q.mean.size(), "fit-quality model");
  const int nq = pixels(q.feature_width);
  if (q.mean.size() != nq || q.basis.rows() != nq || q.basis.cols() < 1)
    throw FormatError("fit-quality model does not match its frame of " + std::to_string(nq) + " pixels");
  require_finite(q.mean, "fit-quality mean");
  require_finite(q.basis, "fit-quality basis");
  q.threshold = r.f64();
  check_range(q.threshold, 0, 1, "fit-quality threshold");
  q.good_median = r.f64();
  q.bad_median = r.f64();
  fd.calibrations = read_detector_calibrations(r, version);
  return fd;
}

void write_info(ByteWriter& w, const TrainingInfo& info) {
  w.u32(static_cast<uint32_t>(info.image_count));
  w.u8(info.mirrored ? 1 : 0);
  w.f64(info.seconds);
  w.str(info.created);
  w.str(info.tool_version);
  w.str(info.command);
}

TrainingInfo read_info(ByteReader& r) {
  TrainingInfo info;
  info.image_count = static_cast<int>(r.u32());
  info.mirrored = r.u8() != 0;
  info.seconds = r.f64();
  info.created = r.str();
  info.tool_version = r.str();
  info.command = r.str();
  return info;
}

// Basis, variances and total variance of one PCA part.
template <typename Scalar>
void read_pca_part(ByteReader& r, int dimension, const std::string& what,
                   Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>& basis, Eigen::VectorXd& variances,
                   double& total) {
  basis = r.matrix<Scalar>();
  variances = r.vector<double>();
  total = r.f64();
  if (basis.rows() != dimension)
    throw FormatError(what + " basis has " + std::to_string(basis.rows()) + " rows, expected " + std::to_string(dimension));
  if (basis.cols() != variances.size())
    throw FormatError(what + " has " + std::to_string(basis.cols()) + " modes but " + std::to_string(variances.size()) +
                      " variances");
  if (basis.cols() == 0) throw FormatError(what + " has no modes");
  require_finite(basis, what + " basis");
  require_finite(variances, what + " variances");
  if ((variances.array() < 0).any()) throw FormatError(what + " has a negative variance");
  if (!std::isfinite(total) || total < variances.sum() * (1 - 1e-6))
    throw FormatError(what + " total variance is smaller than its modes' variance");
  for (Eigen::Index k = 0; k < basis.cols(); ++k)
    if (std::abs(static_cast<double>(basis.col(k).norm()) - 1.0) > 1e-3)
      throw FormatError(what + " basis column " + std::to_string(k) + " is not of unit length");
}

Model parse_sections(const Sections& sections, uint32_t version, const std::string& name) {
  auto section = [&](const char* tag) -> ByteReader {
    auto it = sections.find(tag);
    if (it == sections.end()) throw ModelFileError(name, std::string("missing section ") + tag);
    return ByteReader(it->second.data(), it->second.size());
  };
  std::string current;
  try {
    Model m;
    current = "FRAM";
    ByteReader fr = section("FRAM");
    m.reference_frame = read_frame(fr);
    m.scheme = &scheme_by_name(m.reference_frame.scheme_name);
    // The texture frame is built before the texture model is checked against
    // it: refuse first a frame far larger than section TEXT could describe
    // (its mean alone holds 3 floats a pixel), so that building costs no more
    // than the file's size warrants.
    if (sections.count("TEXT") &&
        0.5 * triangulated_area(m.reference_frame, m.reference_frame.texture_width) * 12 > static_cast<double>(sections.at("TEXT").size()))
      throw FormatError("texture frame of about " +
                        std::to_string(static_cast<long>(triangulated_area(m.reference_frame, m.reference_frame.texture_width))) +
                        " pixels, more than section TEXT holds");
    try {
      m.texture_frame = std::make_shared<TextureFrame>(m.reference_frame.reference_shape, m.reference_frame.triangles, m.reference_frame.texture_width);
    } catch (const std::invalid_argument& e) {
      throw FormatError(e.what());
    }
    const int shape_dim = 2 * m.scheme->point_count;
    const int texture_dim = 3 * m.texture_frame->pixel_count();

    current = "INFO";
    ByteReader ir = section("INFO");
    m.info = read_info(ir);

    current = "SHAP";
    ByteReader sr = section("SHAP");
    m.shape.mean = sr.vector<double>();
    if (m.shape.mean.size() != shape_dim)
      throw FormatError("shape mean has " + std::to_string(m.shape.mean.size()) + " values, expected " + std::to_string(shape_dim));
    require_finite(m.shape.mean, "shape mean");
    read_pca_part<double>(sr, shape_dim, "shape model", m.shape.basis, m.shape.variances, m.shape.total_variance);

    current = "TEXT";
    ByteReader tr = section("TEXT");
    m.texture.mean = tr.vector<float>();
    if (m.texture.mean.size() != texture_dim)
      throw FormatError("texture mean has " + std::to_string(m.texture.mean.size()) + " values, the texture frame needs " +
                        std::to_string(texture_dim));
    require_finite(m.texture.mean, "texture mean");
    read_pca_part<float>(tr, texture_dim, "texture model", m.texture.basis, m.texture.variances,
                         m.texture.total_variance);

    current = "COMB";
    ByteReader cr = section("COMB");
    read_pca_part<double>(cr, m.shape.modes() + m.texture.modes(), "combined model", m.combined.basis,
                          m.combined.variances, m.combined.total_variance);
    for (const auto* r : {&fr, &ir, &sr, &tr, &cr})
      if (r->remaining() != 0) throw FormatError("a section has unexpected trailing bytes");
    if (sections.count("FITD")) {
      current = "FITD";
      ByteReader dr = section("FITD");
      m.fitting = read_fitting(dr, m.reference_frame, *m.scheme, m.shape.modes(), version);
      if (dr.remaining() != 0) throw FormatError("unexpected trailing bytes");
      if (sections.count("lids")) {
        current = "lids";
        ByteReader lr = section("lids");
        m.fitting->eyelids = read_eyelids(lr);
        if (lr.remaining() != 0) throw FormatError("unexpected trailing bytes");
      }
    }
    if (sections.count("eyet")) {
      current = "eyet";
      ByteReader er = section("eyet");
      m.eye_textures = read_eye_textures(er, m.scheme->point_count, m.texture_frame->pixel_count());
      if (er.remaining() != 0) throw FormatError("unexpected trailing bytes");
    }
    for (const auto& [tag, bytes] : sections) {
      current = tag;
      const bool known =
          tag == "FRAM" || tag == "INFO" || tag == "SHAP" || tag == "TEXT" || tag == "COMB" || tag == "FITD";
      // Upper-case first letter: needed to use the model; lower-case: may be skipped.
      if (!known && std::isupper(static_cast<unsigned char>(tag[0])))
        throw FormatError("unknown required section (written by a newer version?)");
    }
    return m;
  } catch (const FormatError& e) {
    throw ModelFileError(name, "section " + current + ": " + e.what());
  }
}

// Reads a model or frame file whole, after checking its size, header and
// section table: a file that cannot be a model is refused before it is read.
std::vector<uint8_t> read_file(const std::string& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw ModelFileError(path, "no such file");
  if (fs::is_directory(path, ec)) throw ModelFileError(path, "is a folder, not a model file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ModelFileError(path, "cannot open for reading (permission denied?)");
  in.seekg(0, std::ios::end);
  const std::streamoff end = in.tellg();
  if (end < 0) throw ModelFileError(path, "cannot read");
  const uint64_t size = static_cast<uint64_t>(end);
  if (size > kMaxFileBytes)
    throw ModelFileError(path, "file is too large to be a model (" + std::to_string(size) + " bytes, at most " +
                                   std::to_string(kMaxFileBytes) + ")");
  if (size >= kHeaderSize) {
    uint8_t header[kHeaderSize];
    in.seekg(0);
    if (!in.read(reinterpret_cast<char*>(header), kHeaderSize)) throw ModelFileError(path, "read error");
    bool is_model = false;
    uint32_t version = 0;
    const uint32_t count = check_header(header, size, path, is_model, version);
    uint64_t at = kHeaderSize;
    for (uint32_t k = 0; k < count; ++k) {
      uint8_t entry[kSectionHeaderSize];
      if (size - at < kSectionHeaderSize) throw ModelFileError(path, "file is truncated inside section table");
      in.seekg(static_cast<std::streamoff>(at));
      if (!in.read(reinterpret_cast<char*>(entry), kSectionHeaderSize)) throw ModelFileError(path, "read error");
      std::string tag;
      uint32_t crc;
      uint64_t length;
      check_section_header(entry, at, size, path, tag, crc, length);
      at += kSectionHeaderSize + length;
    }
    if (at != size) throw ModelFileError(path, "section sizes do not add up to the file size");
  }
  in.seekg(0);
  std::vector<uint8_t> data(static_cast<size_t>(size));
  if (size > 0 && !in.read(reinterpret_cast<char*>(data.data()), static_cast<std::streamsize>(size)))
    throw ModelFileError(path, "read error");
  return data;
}

void write_file_atomically(const std::vector<uint8_t>& bytes, const std::string& path) {
  const std::string tmp = path + ".tmp-" + std::to_string(::getpid());
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw ModelFileError(path, "cannot write (no such folder or permission denied?)");
    out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
    out.flush();
    if (!out) {
      std::remove(tmp.c_str());
      throw ModelFileError(path, "write failed (disk full?)");
    }
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) {
    std::remove(tmp.c_str());
    throw ModelFileError(path, "cannot replace file: " + ec.message());
  }
}

// Basis, variances and total variance of one PCA part (read_pca_part reads them).
template <typename Basis>
void write_pca_part(ByteWriter& w, const Basis& basis, const Eigen::VectorXd& variances, double total) {
  w.matrix(basis);
  w.matrix(variances);
  w.f64(total);
}

}  // namespace

std::vector<uint8_t> serialise_model(const Model& model) {
  std::vector<std::pair<std::string, ByteWriter>> sections(5);
  sections[0].first = "FRAM";
  write_frame(sections[0].second, model.reference_frame);
  sections[1].first = "INFO";
  write_info(sections[1].second, model.info);
  sections[2].first = "SHAP";
  sections[2].second.matrix(model.shape.mean);
  write_pca_part(sections[2].second, model.shape.basis, model.shape.variances, model.shape.total_variance);
  sections[3].first = "TEXT";
  sections[3].second.matrix(model.texture.mean);
  write_pca_part(sections[3].second, model.texture.basis, model.texture.variances, model.texture.total_variance);
  sections[4].first = "COMB";
  write_pca_part(sections[4].second, model.combined.basis, model.combined.variances, model.combined.total_variance);
  uint32_t version = kOldestWrittenFormatVersion;
  if (model.fitting) {
    version = version_for(*model.fitting);
    sections.emplace_back("FITD", ByteWriter());
    write_fitting(sections.back().second, *model.fitting, version);
    if (!model.fitting->eyelids.empty()) {
      sections.emplace_back("lids", ByteWriter());
      write_eyelids(sections.back().second, model.fitting->eyelids);
    }
  }
  if (!model.eye_textures.empty()) {
    sections.emplace_back("eyet", ByteWriter());
    write_eye_textures(sections.back().second, model.eye_textures);
  }
  return container(kModelMagic, sections, version);
}

Model parse_model(const uint8_t* data, size_t size, const std::string& name) {
  bool is_model = false;
  uint32_t version = 0;
  const Sections sections = read_container(data, size, name, is_model, version);
  if (!is_model) throw ModelFileError(name, "is a reference-frame file, not a model");
  return parse_sections(sections, version, name);
}

void save_model(const Model& model, const std::string& path) { write_file_atomically(serialise_model(model), path); }

Model load_model(const std::string& path) {
  const std::vector<uint8_t> data = read_file(path);
  return parse_model(data.data(), data.size(), path);
}

void save_frame(const ReferenceFrame& reference_frame, const std::string& path) {
  std::vector<std::pair<std::string, ByteWriter>> sections(1);
  sections[0].first = "FRAM";
  write_frame(sections[0].second, reference_frame);
  write_file_atomically(container(kFrameMagic, sections, kOldestWrittenFormatVersion), path);
}

ReferenceFrame load_frame(const std::string& path) {
  const std::vector<uint8_t> data = read_file(path);
  bool is_model = false;
  uint32_t version = 0;
  const Sections sections = read_container(data.data(), data.size(), path, is_model, version);
  if (is_model) return parse_sections(sections, version, path).reference_frame;
  auto it = sections.find("FRAM");
  if (it == sections.end()) throw ModelFileError(path, "missing section FRAM");
  try {
    ByteReader r(it->second.data(), it->second.size());
    ReferenceFrame f = read_frame(r);
    TextureFrame check(f.reference_shape, f.triangles, f.texture_width);
    return f;
  } catch (const FormatError& e) {
    throw ModelFileError(path, std::string("section FRAM: ") + e.what());
  } catch (const std::invalid_argument& e) {
    throw ModelFileError(path, std::string("section FRAM: ") + e.what());
  }
}

std::string model_dir_from_environment() {
  const char* dir = std::getenv(kModelDirVariable);
  return dir ? std::string(dir) : std::string();
}

}  // namespace aam
