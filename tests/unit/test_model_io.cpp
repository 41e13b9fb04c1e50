// Model files: round trip, speed, and every rejection of a bad file.
#include <gtest/gtest.h>
#include <zlib.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <fstream>

#include "aam/binary_io.h"
#include "aam/fitter.h"
#include "aam/model_builder.h"
#include "aam/model_io.h"
#include "test_support.h"

using namespace aam;
using testing_support::TempDir;

namespace {

const Model& small_model() {
  static const Model model = [] {
    TempDir dir;
    const auto images = testing_support::write_synthetic_dataset(dir.path(), 12, 21);
    TrainingOptions o;
    o.texture_width = 40;
    o.command = "test";
    return build_model(scheme_by_name("ibug68"), images, o);
  }();
  return model;
}


void write_bytes(const std::string& path, const std::vector<uint8_t>& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
}

// Walks the container (docs/model-format.md) to find a section's payload.
struct SectionSpan {
  size_t header, payload, length;
};
SectionSpan find_section(const std::vector<uint8_t>& bytes, const std::string& tag) {
  uint32_t count;
  std::memcpy(&count, bytes.data() + 12, 4);
  size_t at = 24;
  for (uint32_t k = 0; k < count; ++k) {
    uint64_t length;
    std::memcpy(&length, bytes.data() + at + 8, 8);
    if (std::string(reinterpret_cast<const char*>(bytes.data() + at), 4) == tag) return {at, at + 16, length};
    at += 16 + length;
  }
  throw std::runtime_error("no section " + tag);
}

void fix_crc(std::vector<uint8_t>& bytes, const SectionSpan& s) {
  const uint32_t crc = static_cast<uint32_t>(crc32(crc32(0, Z_NULL, 0), bytes.data() + s.payload, static_cast<uInt>(s.length)));
  std::memcpy(bytes.data() + s.header + 4, &crc, 4);
}

void append_section(std::vector<uint8_t>& bytes, const std::string& tag, const std::vector<uint8_t>& payload) {
  const size_t header = bytes.size();
  bytes.insert(bytes.end(), tag.begin(), tag.end());
  bytes.insert(bytes.end(), 12, 0);
  const uint64_t length = payload.size();
  std::memcpy(bytes.data() + header + 8, &length, 8);
  bytes.insert(bytes.end(), payload.begin(), payload.end());
  fix_crc(bytes, {header, header + 16, payload.size()});
  uint32_t count;
  std::memcpy(&count, bytes.data() + 12, 4);
  ++count;
  std::memcpy(bytes.data() + 12, &count, 4);
  const uint64_t total = bytes.size();
  std::memcpy(bytes.data() + 16, &total, 8);
}

// Expects loading `bytes` to fail with a message naming the file and `words`.
void expect_rejected(const std::vector<uint8_t>& bytes, const std::string& words) {
  TempDir tmp;
  const std::string path = tmp.file("bad.aam");
  write_bytes(path, bytes);
  try {
    load_model(path);
    ADD_FAILURE() << "accepted a model that should fail with '" << words << "'";
  } catch (const ModelFileError& e) {
    const std::string what = e.what();
    EXPECT_EQ(what.rfind(path + ": ", 0), 0u) << what;
    EXPECT_NE(what.find(words), std::string::npos) << what;
  }
}

}  // namespace

TEST(ModelFile, SaveAndLoadReturnTheSameModel) {
  TempDir tmp;
  const Model& m = small_model();
  save_model(m, tmp.file("m.aam"));
  const Model r = load_model(tmp.file("m.aam"));
  EXPECT_EQ(r.scheme, m.scheme);
  EXPECT_EQ(r.reference_frame.id(), m.reference_frame.id());
  EXPECT_EQ(r.reference_frame.reference_shape, m.reference_frame.reference_shape);
  EXPECT_EQ(r.reference_frame.triangles, m.reference_frame.triangles);
  EXPECT_EQ(r.texture_frame->pixel_count(), m.texture_frame->pixel_count());
  EXPECT_EQ(r.shape.mean, m.shape.mean);
  EXPECT_EQ(r.shape.basis, m.shape.basis);
  EXPECT_EQ(r.shape.variances, m.shape.variances);
  EXPECT_EQ(r.texture.mean, m.texture.mean);
  EXPECT_EQ(r.texture.basis, m.texture.basis);
  EXPECT_EQ(r.combined.basis, m.combined.basis);
  EXPECT_EQ(r.combined.total_variance, m.combined.total_variance);
  EXPECT_EQ(r.info.command, "test");
  EXPECT_EQ(r.info.image_count, 12);
  std::string why;
  EXPECT_TRUE(compatible(r, m, &why)) << why;
  // Nothing but the model is left in the folder.
  int files = 0;
  for (const auto& e : std::filesystem::directory_iterator(tmp.path())) files += e.is_regular_file();
  EXPECT_EQ(files, 1);
}

TEST(ModelFile, LoadingTakesMilliseconds) {
  TempDir tmp;
  save_model(small_model(), tmp.file("m.aam"));
  const auto t0 = std::chrono::steady_clock::now();
  const int reps = 20;
  for (int k = 0; k < reps; ++k) load_model(tmp.file("m.aam"));
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count() / reps;
  std::cout << "[ figure ] loading a " << std::filesystem::file_size(tmp.file("m.aam")) / 1024
            << " kB model takes " << ms << " ms\n";
}

TEST(ModelFile, MissingUnreadableAndEmptyFilesAreRefused) {
  TempDir tmp;
  try {
    load_model(tmp.file("nothing.aam"));
    FAIL();
  } catch (const ModelFileError& e) {
    EXPECT_EQ(std::string(e.what()), tmp.file("nothing.aam") + ": no such file");
  }
  try {
    load_model(tmp.path().string());
    FAIL();
  } catch (const ModelFileError& e) {
    EXPECT_NE(std::string(e.what()).find("is a folder"), std::string::npos);
  }
  expect_rejected({}, "too short");
}

TEST(ModelFile, WrongMagicVersionAndSizesAreRefused) {
  const std::vector<uint8_t> good = serialise_model(small_model());
  auto bad = good;
  std::memcpy(bad.data(), "PNGIMAGE", 8);
  expect_rejected(bad, "wrong magic");
  bad = good;
  const uint32_t v99 = 99;
  std::memcpy(bad.data() + 8, &v99, 4);
  expect_rejected(bad, "unsupported format version 99");
  for (size_t cut : {size_t(10), size_t(30), good.size() / 2, good.size() - 1})
    expect_rejected(std::vector<uint8_t>(good.begin(), good.begin() + static_cast<long>(cut)),
                    cut < 24 ? "too short" : "truncated");
  bad = good;
  bad.push_back(0);
  expect_rejected(bad, "trailing data");
}

TEST(ModelFile, CorruptBytesAreCaughtByTheChecksum) {
  const std::vector<uint8_t> good = serialise_model(small_model());
  for (const char* tag : {"FRAM", "SHAP", "TEXT", "COMB", "INFO"}) {
    auto bad = good;
    const SectionSpan s = find_section(bad, tag);
    bad[s.payload + s.length / 2] ^= 0x5a;
    expect_rejected(bad, std::string("section ") + tag + " is corrupt");
  }
}

TEST(ModelFile, NaNAndInconsistentDimensionsAreRefused) {
  {
    Model m = small_model();
    m.texture.basis(3, 1) = std::nanf("");
    const auto bytes = serialise_model(m);
    expect_rejected(bytes, "texture model basis holds NaN");
  }
  {
    Model m = small_model();
    m.shape.mean[0] = std::numeric_limits<double>::infinity();
    expect_rejected(serialise_model(m), "shape mean holds NaN");
  }
  {
    Model m = small_model();
    m.texture.mean.conservativeResize(m.texture.mean.size() - 3);
    expect_rejected(serialise_model(m), "texture mean has");
  }
  {
    Model m = small_model();
    m.combined.basis.conservativeResize(m.combined.basis.rows() - 1, Eigen::NoChange);
    expect_rejected(serialise_model(m), "combined model basis has");
  }
  {
    Model m = small_model();
    m.shape.variances.conservativeResize(m.shape.variances.size() - 1);
    expect_rejected(serialise_model(m), "variances");
  }
  {
    Model m = small_model();
    m.shape.variances[0] = -1;
    expect_rejected(serialise_model(m), "negative variance");
  }
  {
    Model m = small_model();
    m.reference_frame.triangles[0][1] = 99;
    expect_rejected(serialise_model(m), "triangle index 99 out of range");
  }
  {
    Model m = small_model();
    m.reference_frame.scheme_name = "ibug69";
    expect_rejected(serialise_model(m), "unknown landmark scheme 'ibug69'");
  }
}

TEST(ModelFile, AFrameWhoseIdDoesNotMatchItsContentsIsRefused) {
  auto bytes = serialise_model(small_model());
  const SectionSpan s = find_section(bytes, "FRAM");
  // The reference shape's first coordinate sits after the scheme name and the matrix header.
  const size_t first_value = s.payload + 4 + 6 + 9;
  double v;
  std::memcpy(&v, bytes.data() + first_value, 8);
  v += 1e-3;
  std::memcpy(bytes.data() + first_value, &v, 8);
  fix_crc(bytes, s);
  expect_rejected(bytes, "frame id does not match");
}

TEST(ModelFile, UnknownSectionsAreSkippedOnlyWhenOptional) {
  auto bytes = serialise_model(small_model());
  auto optional = bytes;
  append_section(optional, "note", {1, 2, 3});
  TempDir tmp;
  write_bytes(tmp.file("ok.aam"), optional);
  EXPECT_NO_THROW(load_model(tmp.file("ok.aam")));
  append_section(bytes, "XTRA", {1, 2, 3});
  expect_rejected(bytes, "unknown required section");
}

TEST(ModelFile, FrameFilesHoldTheFrameAndAreNotModels) {
  TempDir tmp;
  const Model& m = small_model();
  save_frame(m.reference_frame, tmp.file("f.aamframe"));
  save_model(m, tmp.file("m.aam"));
  EXPECT_EQ(load_frame(tmp.file("f.aamframe")).id(), m.reference_frame.id());
  EXPECT_EQ(load_frame(tmp.file("m.aam")).id(), m.reference_frame.id());
  try {
    load_model(tmp.file("f.aamframe"));
    FAIL();
  } catch (const ModelFileError& e) {
    EXPECT_NE(std::string(e.what()).find("reference-frame file, not a model"), std::string::npos);
  }
}

TEST(ModelFile, SavingIntoAMissingFolderFailsClearly) {
  TempDir tmp;
  try {
    save_model(small_model(), tmp.file("no/such/dir/m.aam"));
    FAIL();
  } catch (const ModelFileError& e) {
    EXPECT_NE(std::string(e.what()).find("cannot write"), std::string::npos);
  }
}

namespace {

// The shape centred and scaled to unit RMS radius, as training leaves a
// reference shape (so that only the property under test is implausible).
Shape normalised(Shape s) {
  s.rowwise() -= s.colwise().mean();
  return s / std::sqrt(s.rowwise().squaredNorm().mean());
}

// Expects loading `bytes` to fail naming `words`, in bounded memory.
void expect_rejected_in_bounded_memory(const std::vector<uint8_t>& bytes, const std::string& words) {
  testing_support::reset_peak_memory();
  const long before = testing_support::peak_memory_kb();
  const auto t0 = std::chrono::steady_clock::now();
  expect_rejected(bytes, words);
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  const long grown = testing_support::peak_memory_kb() - before;
  std::cout << "[ figure ] refused (" << words << ") in " << ms << " ms, peak memory +" << grown << " kB\n";
  EXPECT_LT(grown, 32 * 1024) << "kB allocated for a refused model";
}

}  // namespace

// The crafted model of docs/reliability.md: valid checksums and frame id, a
// reference shape a million times taller than wide (renormalised, as an
// attacker would). Its texture frame's height once overflowed and loading
// allocated without bound.
TEST(ModelFile, AStretchedReferenceShapeIsRefusedBeforeItsFrameIsBuilt) {
  for (double stretch : {4.0, 1e6, 1e100}) {
    Model m = small_model();
    Shape tall = m.reference_frame.reference_shape;
    tall.col(1) *= stretch;
    m.reference_frame.reference_shape = normalised(tall);
    const auto bytes = serialise_model(m);  // checksums and frame id of the stretched frame
    expect_rejected_in_bounded_memory(bytes, "section FRAM: implausible reference shape: its height is");
  }
  // Not renormalised: refused as not of unit radius.
  Model m = small_model();
  m.reference_frame.reference_shape.col(1) *= 1e6;
  expect_rejected_in_bounded_memory(serialise_model(m), "not centred with unit RMS radius");
  // Frame files are checked the same way.
  TempDir tmp;
  save_frame(m.reference_frame, tmp.file("f.aamframe"));
  try {
    load_frame(tmp.file("f.aamframe"));
    ADD_FAILURE() << "accepted a stretched frame file";
  } catch (const ModelFileError& e) {
    EXPECT_NE(std::string(e.what()).find("implausible reference shape"), std::string::npos) << e.what();
  }
}

TEST(ModelFile, ImplausibleTriangulationsAreRefused) {
  {
    Model m = small_model();
    std::swap(m.reference_frame.triangles[5][1], m.reference_frame.triangles[5][2]);
    expect_rejected_in_bounded_memory(serialise_model(m), "triangle 5 is clockwise or has no area");
  }
  {
    Model m = small_model();
    m.reference_frame.triangles[7] = {1, 1, 2};
    expect_rejected_in_bounded_memory(serialise_model(m), "triangle 7 is clockwise or has no area");
  }
  {
    // Every triangle twice: they overlap and cover the face twice.
    Model m = small_model();
    const auto once = m.reference_frame.triangles;
    m.reference_frame.triangles.insert(m.reference_frame.triangles.end(), once.begin(), once.end());
    expect_rejected_in_bounded_memory(serialise_model(m), "of its bounding box");
  }
  {
    Model m = small_model();
    m.reference_frame.triangles.resize(3);
    expect_rejected_in_bounded_memory(serialise_model(m), "of its bounding box");
  }
  {
    Model m = small_model();
    m.reference_frame.reference_shape.col(0).array() += 0.5;
    expect_rejected_in_bounded_memory(serialise_model(m), "not centred");
  }
}

// An empty matrix has no storage: reading one must not hand memcpy its null
// pointer (found by UBSan).
TEST(ModelFile, EmptyMatricesRoundTrip) {
  ByteWriter w;
  w.matrix(Eigen::MatrixXd(0, 5));
  w.matrix(Eigen::MatrixXf(3, 0));
  w.matrix(Eigen::VectorXd());
  ByteReader r(w.bytes().data(), w.bytes().size());
  EXPECT_EQ(r.matrix<double>().cols(), 5);
  EXPECT_EQ(r.matrix<float>().rows(), 3);
  EXPECT_EQ(r.vector<double>().size(), 0);
  EXPECT_EQ(r.remaining(), 0u);
  Model m = small_model();
  m.texture.variances.resize(0);
  m.texture.basis.resize(m.texture.basis.rows(), 0);
  expect_rejected(serialise_model(m), "texture model has no modes");
}

// The file's size, header and section table are checked before it is read
// whole: sparse files (nothing on disk) of up to 2 GiB are refused at once.
TEST(ModelFile, LargeFilesAreRefusedBeforeTheyAreRead) {
  TempDir tmp;
  auto sparse = [&](const std::string& name, const std::vector<uint8_t>& head, std::uintmax_t size) {
    const std::string path = tmp.file(name);
    write_bytes(path, head);
    std::filesystem::resize_file(path, size);  // as truncate -s
    return path;
  };
  auto refused = [&](const std::string& path, const std::string& words) {
    testing_support::reset_peak_memory();
    const long before = testing_support::peak_memory_kb();
    const auto t0 = std::chrono::steady_clock::now();
    try {
      load_model(path);
      ADD_FAILURE() << "accepted " << path;
    } catch (const ModelFileError& e) {
      EXPECT_NE(std::string(e.what()).find(words), std::string::npos) << e.what();
    }
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    const long grown = testing_support::peak_memory_kb() - before;
    std::cout << "[ figure ] " << std::filesystem::file_size(path) << "-byte sparse file refused (" << words << ") in "
              << ms << " ms, peak memory +" << grown << " kB\n";
    EXPECT_LT(grown, 16 * 1024) << "kB allocated for a refused file";
  };
  const std::uintmax_t gib = std::uintmax_t(1) << 30;
  refused(sparse("2g.aam", {}, 2 * gib), "file is too large to be a model (2147483648 bytes, at most 1073741824)");
  refused(sparse("2g1.aam", {}, 2 * gib + 1), "file is too large");
  refused(sparse("zeros.aam", {}, gib), "wrong magic");
  // A valid header declaring the true size, then nothing.
  std::vector<uint8_t> header = serialise_model(small_model());
  header.resize(24);
  uint64_t total = gib;
  std::memcpy(header.data() + 16, &total, 8);
  refused(sparse("header.aam", header, gib), "corrupt section table");
  // A section table whose first section claims the whole file but one byte.
  std::vector<uint8_t> table = serialise_model(small_model());
  table.resize(40);
  const uint64_t length = gib - 40 + 1;
  std::memcpy(table.data() + 24 + 8, &length, 8);
  std::memcpy(table.data() + 16, &total, 8);
  refused(sparse("table.aam", table, gib), "section FRAM runs past the end of the file");
  total = gib + 7;
  std::memcpy(header.data() + 16, &total, 8);
  refused(sparse("short.aam", header, gib), "file is truncated");
}

// Frames are built before the matrices that use them are checked: a frame far
// larger than its file's sections could describe is refused before it is
// built, so that a small file cannot cost a large one's memory.
TEST(ModelFile, FramesLargerThanTheirSectionsAreRefusedBeforeTheyAreBuilt) {
  Model m = small_model();
  m.reference_frame.texture_width = 2048;  // a 2048-pixel-wide frame, a 40-pixel-wide texture model
  expect_rejected_in_bounded_memory(serialise_model(m), "more than section TEXT holds");
  Model fitted = *testing_support::shipped_model("generic-ibug68.aam");
  fitted.fitting->stages[2].feature_width = 512;
  const long features = static_cast<long>(fitted.fitting->stages[2].weights.cols()) - 1;
  expect_rejected_in_bounded_memory(serialise_model(fitted),
                                    "section FITD: fitting stage 2 has " + std::to_string(features) + " features");
  fitted = *testing_support::shipped_model("generic-ibug68.aam");
  fitted.fitting->quality.feature_width = 500;
  expect_rejected_in_bounded_memory(serialise_model(fitted), "section FITD: fit-quality model has");
}

// Version 3: a stage's features are stored with it; a model of grey features
// only is still written as version 2, so that older builds read it.
TEST(ModelFile, GradientFeatureStagesAreStoredAndGreyModelsStayVersion2) {
  const auto version_of = [](const std::vector<uint8_t>& bytes) {
    uint32_t v;
    std::memcpy(&v, bytes.data() + 8, 4);
    return v;
  };
  // (A shipped model of grey features: the person-specific ones.)
  const Model& shipped = *testing_support::shipped_model("franck-ibug68.aam");
  ASSERT_FALSE(shipped.fitting->stages[0].features.has_gradient());
  EXPECT_EQ(version_of(serialise_model(shipped)), kOldestWrittenFormatVersion);
  EXPECT_EQ(version_of(serialise_model(small_model())), kOldestWrittenFormatVersion);
  Model m = shipped;
  FittingData& fd = *m.fitting;
  const FeatureSpec spec{FeatureKind::GreyGradient, 5, 6};
  RegressionStage& s = fd.stages[1];
  s.features = spec;
  const auto frame = make_feature_frame(m.reference_frame.reference_shape, *m.scheme, s.feature_width, fd.outline_margin);
  s.weights = Eigen::MatrixXf::Random(s.weights.rows(), feature_count(*frame, spec) + 1);
  const std::vector<uint8_t> bytes = serialise_model(m);
  EXPECT_EQ(version_of(bytes), 3u);
  TempDir tmp;
  write_bytes(tmp.file("g.aam"), bytes);
  const Model r = load_model(tmp.file("g.aam"));
  ASSERT_EQ(r.fitting->stages.size(), fd.stages.size());
  for (size_t k = 0; k < fd.stages.size(); ++k) {
    EXPECT_EQ(r.fitting->stages[k].features, fd.stages[k].features) << k;
    EXPECT_EQ(r.fitting->stages[k].weights, fd.stages[k].weights) << k;
  }
  EXPECT_EQ(r.fitting->stages[1].features.cell, 5);
  EXPECT_EQ(r.fitting->stages[1].features.bins, 6);
  EXPECT_EQ(r.fitting->stages[0].features.kind, FeatureKind::Grey);

  // A stage whose weights do not match its features, an unknown kind, and
  // cells or bins out of range are refused.
  Model bad = m;
  bad.fitting->stages[1].weights = shipped.fitting->stages[1].weights;
  expect_rejected(serialise_model(bad), "section FITD: fitting stage 1 is");
  bad = m;
  bad.fitting->stages[1].features.kind = static_cast<FeatureKind>(7);
  expect_rejected(serialise_model(bad), "fitting stage 1: unknown feature kind");
  bad = m;
  bad.fitting->stages[1].features.cell = 17;
  expect_rejected(serialise_model(bad), "fitting stage 1: gradient cell size out of range");
  bad = m;
  bad.fitting->stages[1].features.bins = 1;
  expect_rejected(serialise_model(bad), "fitting stage 1: gradient bin count out of range");
}

TEST(ModelFile, EyelidRegressionsAreStoredInAnOptionalSection) {
  Model m = *testing_support::shipped_model("franck-ibug68.aam");
  m.fitting->eyelids = EyelidModel();
  // A model without them has no section "lids".
  EXPECT_THROW(find_section(serialise_model(m), "lids"), std::runtime_error);
  for (double range : {4.0, 2.0})
    m.fitting->eyelids.stages.push_back({range, Eigen::MatrixXf::Random(kEyelidPoints, EyelidLayout::features + 1)});
  const std::vector<uint8_t> bytes = serialise_model(m);
  TempDir tmp;
  write_bytes(tmp.file("e.aam"), bytes);
  const Model r = load_model(tmp.file("e.aam"));
  ASSERT_EQ(r.fitting->eyelids.stages.size(), 2u);
  for (size_t k = 0; k < 2; ++k) {
    EXPECT_EQ(r.fitting->eyelids.stages[k].range, m.fitting->eyelids.stages[k].range);
    EXPECT_EQ(r.fitting->eyelids.stages[k].weights, m.fitting->eyelids.stages[k].weights);
  }
  // Optional (lower-case): a build that does not know it could skip it, and
  // the file's version is what the rest of it needs.
  uint32_t version;
  std::memcpy(&version, bytes.data() + 8, 4);
  EXPECT_EQ(version, kOldestWrittenFormatVersion);

  Model bad = m;
  bad.fitting->eyelids.stages[1].weights = Eigen::MatrixXf::Random(kEyelidPoints, 12);
  expect_rejected(serialise_model(bad), "section lids: eyelid stage of 8x12 weights");
  bad = m;
  bad.fitting->eyelids.stages[0].weights(3, 5) = std::nanf("");
  expect_rejected(serialise_model(bad), "section lids: eyelid weights are not finite");
  bad = m;
  bad.fitting->eyelids.stages[0].range = 0;
  expect_rejected(serialise_model(bad), "section lids: eyelid stage range is out of range");
  // Features sampled another way than this build samples them.
  std::vector<uint8_t> other = bytes;
  const SectionSpan lids = find_section(other, "lids");
  const double spacing = 0.02;
  std::memcpy(other.data() + lids.payload, &spacing, 8);
  fix_crc(other, lids);
  expect_rejected(other, "section lids: eyelid features sampled otherwise");
}

TEST(ModelFile, EyeTexturesAreStoredInAnOptionalSection) {
  Model m = *testing_support::shipped_model("franck-ibug68.aam");
  m.eye_textures = EyeTextures();
  EXPECT_THROW(find_section(serialise_model(m), "eyet"), std::runtime_error);
  for (int e = 0; e < 2; ++e) {
    EyeTexture eye;
    eye.upper = {37 + 6 * e, 38 + 6 * e};
    eye.lower = {41 + 6 * e, 40 + 6 * e};
    eye.corner_a = 36 + 6 * e;
    eye.corner_b = 39 + 6 * e;
    eye.pixels = {100 + e, 200, 300};
    eye.weights = Eigen::Vector3f(1.0f, 0.5f, 0.25f);
    eye.at_mean = Eigen::VectorXf::Random(9);
    eye.per_opening = Eigen::VectorXf::Random(9);
    eye.mean_opening = 0.1, eye.min_opening = 0.05, eye.max_opening = 0.15;
    m.eye_textures.eyes.push_back(eye);
  }
  const std::vector<uint8_t> bytes = serialise_model(m);
  TempDir tmp;
  write_bytes(tmp.file("e.aam"), bytes);
  const Model r = load_model(tmp.file("e.aam"));
  ASSERT_EQ(r.eye_textures.eyes.size(), 2u);
  for (size_t e = 0; e < 2; ++e) {
    const EyeTexture &a = m.eye_textures.eyes[e], &b = r.eye_textures.eyes[e];
    EXPECT_EQ(a.upper, b.upper);
    EXPECT_EQ(a.lower, b.lower);
    EXPECT_EQ(a.corner_a, b.corner_a);
    EXPECT_EQ(a.corner_b, b.corner_b);
    EXPECT_EQ(a.pixels, b.pixels);
    EXPECT_EQ(a.weights, b.weights);
    EXPECT_EQ(a.at_mean, b.at_mean);
    EXPECT_EQ(a.per_opening, b.per_opening);
    EXPECT_EQ(a.mean_opening, b.mean_opening);
    EXPECT_EQ(a.min_opening, b.min_opening);
    EXPECT_EQ(a.max_opening, b.max_opening);
  }
  uint32_t version;
  std::memcpy(&version, bytes.data() + 8, 4);
  EXPECT_EQ(version, kOldestWrittenFormatVersion);

  Model bad = m;
  bad.eye_textures.eyes[1].pixels[2] = m.pixel_count();
  expect_rejected(serialise_model(bad), "section eyet: an eye's texture pixel out of range");
  bad = m;
  bad.eye_textures.eyes[0].at_mean(4) = std::nanf("");
  expect_rejected(serialise_model(bad), "section eyet: an eye's texture is not finite");
  bad = m;
  bad.eye_textures.eyes[0].upper[1] = 68;
  expect_rejected(serialise_model(bad), "section eyet: an eye's lid point out of range");
  bad = m;
  bad.eye_textures.eyes[0].weights(1) = -0.5f;
  expect_rejected(serialise_model(bad), "section eyet: an eye's blending weights outside 0 to 1");
}
