// Model files: round trip, speed, and every rejection of a bad file.
#include <gtest/gtest.h>
#include <zlib.h>

#include <chrono>
#include <cstring>
#include <fstream>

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
  EXPECT_EQ(r.frame.id(), m.frame.id());
  EXPECT_EQ(r.frame.reference_shape, m.frame.reference_shape);
  EXPECT_EQ(r.frame.triangles, m.frame.triangles);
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
    m.frame.triangles[0][1] = 99;
    expect_rejected(serialise_model(m), "triangle index 99 out of range");
  }
  {
    Model m = small_model();
    m.frame.scheme_name = "ibug69";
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
  save_frame(m.frame, tmp.file("f.aamframe"));
  save_model(m, tmp.file("m.aam"));
  EXPECT_EQ(load_frame(tmp.file("f.aamframe")).id(), m.frame.id());
  EXPECT_EQ(load_frame(tmp.file("m.aam")).id(), m.frame.id());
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
