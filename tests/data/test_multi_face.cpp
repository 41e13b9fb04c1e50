// Several people in one picture, composed at test time from the shared data
// (tests/support/compositions.h): every visible face is swapped in nearly
// every frame, none is pasted twice, no track moves from one person to
// another, and with conceal no visible face is ever shown bare.
//
// Prints the figures of docs/results.md ("Several faces"). With
// AAM_DUMP_DIR set, writes every output frame where a visible face was
// neither swapped nor hidden there, for looking at.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <opencv2/imgcodecs.hpp>

#include "aam/face_swap.h"
#include "compositions.h"
#include "test_support.h"

using namespace aam;
using namespace testing_support;

namespace {

std::string g_data;

SwapOptions offline() {
  SwapOptions o;
  o.background_detection = false;  // every run the same
  return o;
}

struct CompositionRun {
  CompositionScore score;
  std::string name;
};

std::vector<CompositionRun> run_all(const SwapOptions& options, const char* label) {
  const auto generic = shipped_model("generic-ibug68.aam");
  const auto targets = std::vector<std::shared_ptr<const Model>>{shipped_model("franck-ibug68.aam"),
                                                                  shipped_model("cap12-ibug68.aam")};
  FaceSwapper swapper(generic, targets, options);
  const char* dump = std::getenv("AAM_DUMP_DIR");
  std::vector<CompositionRun> runs;
  std::printf("\n%s\n", label);
  std::printf("  %-40s %7s %9s %9s %7s %7s %7s\n", "composition", "faces", "swapped", "hidden", "twice", "idchg", "jumps");
  for (const Composition& c : multi_face_compositions(g_data)) {
    const CompositionScore s =
        score_composition(c, swapper, [&](int i, const ComposedFrame& out, const std::vector<FaceReport>&, bool missed) {
          if (dump && missed)
            cv::imwrite(std::string(dump) + "/" + std::string(label).substr(0, 9) + "-" + std::to_string(runs.size()) +
                            "-" + std::to_string(i) + ".jpg",
                        out.image);
        });
    std::printf("  %-40s %7d %8.1f%% %8.1f%% %7d %7d %7d\n", c.name.c_str(), s.visible, 100 * s.swapped_share(),
                100 * s.hidden_share(), s.pasted_twice, s.id_changes, s.wrong_person);
    if (!s.not_swapped.empty()) {
      std::printf("    not swapped (frame:person):");
      for (size_t k = 0; k < s.not_swapped.size() && k < 40; ++k)
        std::printf(" %d:%d", s.not_swapped[k].first, s.not_swapped[k].second);
      std::printf("%s\n", s.not_swapped.size() > 40 ? " ..." : "");
    }
    runs.push_back({s, c.name});
  }
  return runs;
}

}  // namespace

TEST(SeveralFaces, EveryVisibleFaceIsSwappedOnceAndKeepsItsTrack) {
  for (const CompositionRun& r : run_all(offline(), "face swap, conceal=none")) {
    SCOPED_TRACE(r.name);
    EXPECT_GE(r.score.swapped_share(), 0.98) << "every visible face swapped in >= 98 % of frames";
    EXPECT_EQ(r.score.pasted_twice, 0);
    EXPECT_EQ(r.score.wrong_person, 0) << "a track moved from one person to another";
  }
}

TEST(SeveralFaces, WithConcealNoVisibleFaceIsShownBare) {
  SwapOptions o = offline();
  o.conceal = ConcealMode::Blur;
  for (const CompositionRun& r : run_all(o, "face swap, conceal=blur")) {
    SCOPED_TRACE(r.name);
    EXPECT_EQ(r.score.hidden, r.score.visible) << "faces shown bare";
  }
}

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  g_data = require_shared_data({"webcam_cap12", "fgnet_talking_face", "ibug_300w_helen_testset", "imm_face_db"});
  return RUN_ALL_TESTS();
}
