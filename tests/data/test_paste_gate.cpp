// Only good fits are pasted: every face the shipped generic model swaps on
// the annotated HELEN stills is checked against the ground truth. A face
// pasted from a fit that missed the face (NME over 0.15) is the garbled
// frame a privacy user sees, so none may be; faces not pasted are counted
// (they pass unchanged, or are concealed with conceal on).
//
// Prints the figures of docs/results.md ("Only good fits are pasted"),
// separately for the photos 0-199 the model learnt from and 200-249 held
// back. With AAM_DUMP_DIR set, writes the worst pasted faces for looking at;
// AAM_PRINT_FITS lists every pasted fit, AAM_PRINT_REFUSED the fits of an
// annotated face that were not pasted.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <opencv2/imgcodecs.hpp>

#include "aam/face_swap.h"
#include "aam/face_tracks.h"
#include "aam/dataset.h"
#include "aam/fitter_training.h"
#include "data_sets.h"
#include "test_support.h"

using namespace aam;
using namespace testing_support;

namespace {

std::string g_data;

struct PastedFit {
  std::string image;
  double nme = 0;
  double quality = 0;
};

struct GateRun {
  int photos = 0, pasted = 0, not_pasted = 0;
  std::vector<PastedFit> fits;  // one per pasted annotated face
  double worst() const {
    double w = 0;
    for (const auto& f : fits) w = std::max(w, f.nme);
    return w;
  }
  int over(double limit) const {
    return static_cast<int>(std::count_if(fits.begin(), fits.end(), [&](const PastedFit& f) { return f.nme > limit; }));
  }
};

GateRun run(FaceSwapper& swapper, const std::vector<TrainingImage>& stills) {
  GateRun r;
  const LandmarkScheme& scheme = scheme_by_name("ibug68");
  for (const TrainingImage& im : stills) {
    cv::Mat img = cv::imread(im.image_path);
    if (img.empty()) continue;
    ++r.photos;
    swapper.reset();  // an unrelated photo: searched afresh
    const cv::Mat original = img.clone();
    const auto& reports = swapper.process(img, PixelLayout::bgr());
    const cv::Rect truth_box = face_region(im.shape);
    bool pasted_on_it = false;
    for (const FaceReport& f : reports) {
      if (std::getenv("AAM_PRINT_REFUSED") && f.outcome != FaceOutcome::Swapped && f.landmarks.rows() > 0 &&
          same_face(f.region, truth_box))
        std::printf("    refused %s nme %.4f quality %.4f\n", file_stem(im.image_path).c_str(),
                    normalised_error(scheme, f.landmarks, im.shape), f.quality);
      if (f.outcome != FaceOutcome::Swapped || f.landmarks.rows() == 0) continue;
      // Other people in the photo are not annotated: only a paste that
      // overlaps the annotated face can be judged.
      if (!same_face(f.region, truth_box)) continue;
      pasted_on_it = true;
      const double nme = normalised_error(scheme, f.landmarks, im.shape);
      r.fits.push_back({im.image_path, nme, f.quality});
      if (const char* dump = std::getenv("AAM_DUMP_DIR"); dump && nme > 0.1) {
        cv::Mat both;
        cv::hconcat(original, img, both);
        cv::imwrite(std::string(dump) + "/gate-" + std::to_string(static_cast<int>(1000 * nme)) + "-" +
                        file_stem(im.image_path) + ".jpg",
                    both);
      }
    }
    pasted_on_it ? ++r.pasted : ++r.not_pasted;
  }
  return r;
}

void print(const char* label, const GateRun& r) {
  std::vector<double> e;
  for (const auto& f : r.fits) e.push_back(f.nme);
  std::sort(e.begin(), e.end());
  const auto at = [&](double q) { return e.empty() ? 0.0 : e[std::min(e.size() - 1, static_cast<size_t>(q * e.size()))]; };
  std::printf("[ figure ] %s: %d photos, annotated face pasted on %d, not pasted on %d; pasted fits NME median %.3f, "
              "p90 %.3f, worst %.3f, over 0.1: %d, over 0.15: %d\n",
              label, r.photos, r.pasted, r.not_pasted, at(0.5), at(0.9), r.worst(), r.over(0.1), r.over(0.15));
  std::vector<PastedFit> worst = r.fits;
  std::sort(worst.begin(), worst.end(), [](const PastedFit& a, const PastedFit& b) { return a.nme > b.nme; });
  if (std::getenv("AAM_PRINT_FITS"))
    for (const auto& f : r.fits) std::printf("    fit %s nme %.4f quality %.4f\n", file_stem(f.image).c_str(), f.nme, f.quality);
  for (size_t k = 0; k < worst.size() && k < 3; ++k)
    std::printf("    worst pasted: %s NME %.3f quality %.3f\n", file_stem(worst[k].image).c_str(), worst[k].nme,
                worst[k].quality);
}

// Checks the gate with the given options: prints the figures and returns the
// number of learnt photos whose face is pasted.
int check_gate(const char* label, const std::vector<TrainingImage>& helen, const SwapOptions& o) {
  FaceSwapper swapper(shipped_model("generic-ibug68.aam"), shipped_model("franck-ibug68.aam"), o);
  const GateRun learnt = run(swapper, std::vector<TrainingImage>(helen.begin(), helen.begin() + 200));
  const GateRun held = run(swapper, std::vector<TrainingImage>(helen.begin() + 200, helen.end()));
  std::printf("%s:\n", label);
  print("HELEN 0-199 (learnt by the shipped generic model)", learnt);
  print("HELEN 200-249 (held back)", held);
  // The faces the model never saw: none pasted wrong.
  EXPECT_EQ(held.over(0.15), 0) << "a pasted fit missed the face (worst NME " << held.worst() << ")";
  // On the photos it learnt from, at most one in a hundred pasted (today
  // none; in earlier models 3048153244_1, a greyscale face turned up, where
  // two starts agreed on a fit shifted up the forehead).
  EXPECT_LE(learnt.over(0.15), learnt.pasted / 100) << "pasted fits that missed the face (worst NME " << learnt.worst() << ")";
  // The gate must not buy that by pasting nothing: 49 of the 50 held-back
  // faces are pasted today with a video's starts, 50 with a photo's.
  EXPECT_GE(held.pasted, 45) << "of 50 held-back faces";
  return learnt.pasted;
}

}  // namespace

TEST(PasteGate, NoPastedFitMissesTheFace) {
  const auto helen = load_annotated(g_data + "/ibug_300w_helen_testset", "", scheme_by_name("ibug68"));
  ASSERT_EQ(helen.size(), 250u);
  SwapOptions video;
  video.background_detection = false;
  const int video_pasted = check_gate("A video's first frame (SwapOptions)", helen, video);
  // Unrelated photos (aamtool swap --stills) fit from more starts: more
  // faces pasted, still none that missed.
  const int photo_pasted = check_gate("Unrelated photos (still_photo_options)", helen, still_photo_options(video));
  EXPECT_GT(photo_pasted, video_pasted) << "a photo's extra starts paste more of the learnt faces";
}

// A photo's restarts from its best fit (TrackerOptions::box_confirmations)
// vouch for a face they all end on, and not for a wrong minimum they hold
// only loosely.
TEST(PasteGate, RestartsVouchForAFaceTheyHoldTightlyAndNotForASign) {
  const auto helen = load_annotated(g_data + "/ibug_300w_helen_testset", "", scheme_by_name("ibug68"));
  ASSERT_EQ(helen.size(), 250u);
  const auto photo = [&](const std::string& stem) {
    for (const TrainingImage& im : helen)
      if (file_stem(im.image_path) == stem) return std::vector<TrainingImage>{im};
    ADD_FAILURE() << stem << " not in HELEN";
    return std::vector<TrainingImage>{};
  };
  SwapOptions confirmed = still_photo_options(SwapOptions());
  confirmed.background_detection = false;
  SwapOptions unconfirmed = confirmed;
  unconfirmed.tracker.box_confirmations = 0;
  FaceSwapper with(shipped_model("generic-ibug68.aam"), shipped_model("franck-ibug68.aam"), confirmed);
  FaceSwapper without(shipped_model("generic-ibug68.aam"), shipped_model("franck-ibug68.aam"), unconfirmed);
  if (std::getenv("AAM_LIST_RESTART_PHOTOS")) {
    // For a new model: the photos of HELEN 0-199 that this test can use.
    for (size_t i = 0; i < 200; ++i) {
      const std::vector<TrainingImage> one{helen[i]};
      if (run(without, one).pasted != 0) continue;
      const GateRun after = run(with, one);
      if (after.pasted == 1 && after.worst() < 0.05)
        std::printf("[ candidate ] %s (NME %.3f)\n", file_stem(helen[i].image_path).c_str(), after.worst());
    }
  }
  // Faces whose starts disagreed, each held by both restarts (HELEN 0-199):
  // a boy turned away, a frowning boy with a girl behind him (the only two
  // of the 200 with the shipped model).
  for (const char* stem : {"3067126321_1", "3004338997_1"}) {
    const GateRun before = run(without, photo(stem));
    EXPECT_EQ(before.pasted, 0) << stem
                                << " was pasted without restarts: pick another photo for this test"
                                   " (AAM_LIST_RESTART_PHOTOS=1 lists them)";
    const GateRun after = run(with, photo(stem));
    EXPECT_EQ(after.pasted, 1) << stem;
    EXPECT_LT(after.worst(), 0.05) << stem;
  }
  // A round shop sign beside the annotated woman, which the CNN takes for a
  // face (score 0.998) and the fit holds at quality 0.83: nothing may be
  // pasted on it, only on her.
  const auto sign_photo = photo("3173901928_1");
  ASSERT_EQ(sign_photo.size(), 1u);
  cv::Mat img = cv::imread(sign_photo[0].image_path);
  ASSERT_FALSE(img.empty());
  with.reset();
  int swapped = 0;
  for (const FaceReport& f : with.process(img, PixelLayout::bgr())) {
    if (f.outcome != FaceOutcome::Swapped) continue;
    ++swapped;
    EXPECT_TRUE(same_face(f.region, face_region(sign_photo[0].shape)))
        << "a face was pasted at " << f.region << ", away from the annotated woman";
  }
  EXPECT_EQ(swapped, 1);
}

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  g_data = require_shared_data({"ibug_300w_helen_testset"});
  return RUN_ALL_TESTS();
}
