// Writes the seed corpus of a fuzz target into a folder (tests/fuzz/run_fuzz.sh
// calls it before each run; nothing of it is kept in the tree).
//
//   make_fuzz_seeds model|pts|asf DIR
//
// model: each shipped model shrunk to a few kilobytes (its reference frame
// at texture width 16, its first shape and texture modes, two fitting stages
// on 8- and 10-pixel feature frames, its detector settings), a model trained
// on synthetic faces (tests/support) with such fitting data, and a frame
// file. Small seeds keep every execution fast while covering every section.
// pts, asf: landmark files as the tests write them (synthetic faces in the
// ibug68 and imm58 conventions) and the small edge cases of the unit tests.
// Never reads ../shared/data.
#include <Eigen/QR>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>

#include "aam/detector.h"
#include "aam/fitter.h"
#include "aam/landmark_io.h"
#include "aam/model_io.h"
#include "test_support.h"

namespace fs = std::filesystem;

namespace {

void write_bytes(const fs::path& path, const std::vector<uint8_t>& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  if (!out) throw std::runtime_error(path.string() + ": cannot write");
}

void write_text(const fs::path& path, const std::string& text) {
  std::ofstream(path, std::ios::binary | std::ios::trunc) << text;
}

// The first `k` columns of `m`, orthonormalised.
template <typename Matrix>
Matrix orthonormal_columns(const Matrix& m, int k) {
  const Matrix head = m.leftCols(k);
  Eigen::HouseholderQR<Matrix> qr(head);
  return qr.householderQ() * Matrix::Identity(head.rows(), k);
}

// Fitting data of the right sizes for `model`: two stages on small feature
// frames, weights taken from `like` where it has them (or small pseudo-random
// values), its detector settings.
aam::FittingData small_fitting(const aam::Model& model, const aam::FittingData& like) {
  aam::FittingData fd = like;
  fd.stages.clear();
  std::mt19937 gen(7);
  std::normal_distribution<float> normal(0.0f, 0.01f);
  const int rows = 4 + model.shape.modes();
  for (double width : {8.0, 10.0}) {
    const int features = aam::make_feature_frame(model.reference_frame.reference_shape, *model.scheme, width, fd.outline_margin)->pixel_count();
    aam::RegressionStage s;
    s.feature_width = width;
    s.weights.resize(rows, features + 1);
    for (int r = 0; r < rows; ++r)
      for (int c = 0; c <= features; ++c)
        s.weights(r, c) = !like.stages.empty() && r < like.stages[0].weights.rows() && c < like.stages[0].weights.cols()
                              ? like.stages[0].weights(r, c)
                              : normal(gen);
    fd.stages.push_back(std::move(s));
  }
  aam::QualityModel& q = fd.quality;
  const int features = aam::make_feature_frame(model.reference_frame.reference_shape, *model.scheme, 8, fd.outline_margin)->pixel_count();
  q.feature_width = 8;
  Eigen::MatrixXf basis = Eigen::MatrixXf::NullaryExpr(features, 2, [&]() { return normal(gen); });
  q.basis = orthonormal_columns(basis, 2);
  q.mean = like.quality.mean.size() >= features ? Eigen::VectorXf(like.quality.mean.head(features))
                                                 : Eigen::VectorXf::Constant(features, 0.5f);
  return fd;
}

// `big` in a texture frame 16 pixels wide, with at most 3 shape and 2
// texture modes and small fitting data.
aam::Model shrink(const aam::Model& big) {
  aam::Model m;
  m.scheme = big.scheme;
  m.reference_frame = big.reference_frame;
  m.reference_frame.texture_width = 16;  // a new frame: serialise_model writes its id
  m.texture_frame = std::make_shared<aam::TextureFrame>(m.reference_frame.reference_shape, m.reference_frame.triangles, 16);
  m.info = big.info;
  const int ks = std::min(3, big.shape.modes()), kt = std::min(2, big.texture.modes());
  m.shape = big.shape;
  m.shape.basis = big.shape.basis.leftCols(ks);
  m.shape.variances = big.shape.variances.head(ks);
  // The mean texture sampled at the small frame's pixels.
  const aam::TextureFrame& small = *m.texture_frame;
  const aam::TextureFrame& large = *big.texture_frame;
  const int n = small.pixel_count();
  m.texture.mean.resize(3 * n);
  Eigen::MatrixXf basis(3 * n, kt);
  for (int k = 0; k < n; ++k) {
    const auto& p = small.pixels()[k];
    const Eigen::Vector2d ref = (Eigen::Vector2d(p.x, p.y) - small.origin()) / small.scale();
    const Eigen::Vector2d at = ref * large.scale() + large.origin();
    const int x = std::clamp(static_cast<int>(std::lround(at.x())), 0, large.width() - 1);
    const int y = std::clamp(static_cast<int>(std::lround(at.y())), 0, large.height() - 1);
    const int j = std::max(0, large.index_at(x, y));
    m.texture.mean.segment<3>(3 * k) = big.texture.mean.segment<3>(3 * j);
    basis.row(3 * k) = big.texture.basis.row(3 * j).head(kt);
    basis.row(3 * k + 1) = big.texture.basis.row(3 * j + 1).head(kt);
    basis.row(3 * k + 2) = big.texture.basis.row(3 * j + 2).head(kt);
  }
  m.texture.basis = orthonormal_columns(basis, kt);
  m.texture.variances = big.texture.variances.head(kt);
  m.texture.total_variance = big.texture.total_variance;
  const int kc = std::min(3, ks + kt);
  m.combined.basis = Eigen::MatrixXd::Identity(ks + kt, kc);
  m.combined.variances = Eigen::VectorXd::Constant(kc, 0.01);
  m.combined.total_variance = 0.01 * (ks + kt);
  if (big.fitting) m.fitting = small_fitting(m, *big.fitting);
  return m;
}

void model_seeds(const fs::path& dir) {
  for (const char* name : {"generic-ibug68.aam", "franck-ibug68.aam", "cap12-ibug68.aam"}) {
    const aam::Model big = aam::load_model(testing_support::shipped_model_path(name));
    const aam::Model small = shrink(big);
    const auto bytes = aam::serialise_model(small);
    aam::parse_model(bytes.data(), bytes.size(), name);  // a seed must load
    write_bytes(dir / (std::string("shipped-") + name), bytes);
  }
  testing_support::TempDir faces;
  aam::TrainingOptions o;
  o.texture_width = 16;
  o.shape_modes = aam::ModeSelection::count(3);
  o.texture_modes = aam::ModeSelection::count(2);
  o.threads = 1;
  o.command = "make_fuzz_seeds";
  aam::Model synthetic = aam::build_model(aam::scheme_by_name("ibug68"),
                                          testing_support::write_synthetic_dataset(faces.path(), 8, 5, 120), o);
  write_bytes(dir / "synthetic-nofit.aam", aam::serialise_model(synthetic));
  synthetic.fitting = small_fitting(synthetic, aam::FittingData());
  aam::DetectorCalibration d;
  d.detector = aam::kHaarCascade;
  d.scale_ratio = 1.1, d.offset_y = 0.05, d.scale_sd = 0.1, d.offset_sd = 0.05, d.rotation_sd = 0.05;
  synthetic.fitting->calibrations = {d};
  const auto bytes = aam::serialise_model(synthetic);
  aam::parse_model(bytes.data(), bytes.size(), "synthetic");
  write_bytes(dir / "synthetic.aam", bytes);
  aam::save_frame(synthetic.reference_frame, (dir / "synthetic.aamframe").string());
}

void pts_seeds(const fs::path& dir) {
  testing_support::TempDir faces;
  const auto images = testing_support::write_synthetic_dataset(faces.path(), 2, 3, 80);
  for (size_t k = 0; k < images.size(); ++k)
    fs::copy_file(fs::path(images[k].image_path).replace_extension(".pts"), dir / ("synthetic" + std::to_string(k) + ".pts"));
  aam::write_pts((dir / "zero-based.pts").string(), testing_support::synthetic_ibug68_shape().topRows(5), 0.0);
  write_text(dir / "crlf.pts", "version: 1\r\nn_points:  2\r\n\r\n{\r\n3 4\r\n5 6\r\n}\r\n");
  write_text(dir / "short.pts", "version: 1\nn_points: 3\n{\n1 2\n3 4\n}\n");
}

void asf_seeds(const fs::path& dir) {
  const aam::LandmarkScheme& imm = aam::scheme_by_name("imm58");
  std::mt19937 gen(11);
  std::uniform_real_distribution<double> u(0, 480);
  aam::Shape s(imm.point_count, 2);
  for (int i = 0; i < s.rows(); ++i) s(i, 0) = u(gen), s(i, 1) = u(gen);
  aam::write_asf((dir / "imm58.asf").string(), s, imm, 640, 480, "face.jpg");
  write_text(dir / "extra-columns.asf",
             "# comment\n\n3\n\n# points\n0 \t4 \t0.5 \t0.25 \t0 \t0 \t1\n"
             "0 \t4 \t0.1 \t0.2 \t1 \t0 \t2\t0.00\t0.00\t0.00\n0 \t4 \t1.0 \t1.0 \t2 \t1 \t2\n\n#\n# host image\n#\nface.jpg\n");
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: %s model|pts|asf DIR\n", argv[0]);
    return 2;
  }
  try {
    const std::string kind = argv[1];
    const fs::path dir = argv[2];
    fs::create_directories(dir);
    if (kind == "model")
      model_seeds(dir);
    else if (kind == "pts")
      pts_seeds(dir);
    else if (kind == "asf")
      asf_seeds(dir);
    else
      throw std::invalid_argument("unknown seed kind '" + kind + "'");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "make_fuzz_seeds: %s\n", e.what());
    return 1;
  }
  return 0;
}
