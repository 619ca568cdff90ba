// Both likelihood plugins' foreground on synthesized frames: the floor shadow that the
// synthesizer casts is foreground with foreground_shadows "keep" and not with "suppress"; a
// sequence's ignore masks (SequenceInput::masks) are never foreground.
#include <gtest/gtest.h>

#include <filesystem>
#include <iostream>
#include <opencv2/imgproc.hpp>

#include "mocap/body_model.h"
#include "mocap/likelihood.h"
#include "mocap/sequence.h"
#include "mocap/synth.h"
#include "test_util.h"

namespace mocap {
namespace {

// A 1-frame synthetic walk with or without the floor shadow, the same otherwise (the noise is
// seeded by the seed, frame and camera), made once and reused.
std::string Walk(const BodyModel& model, bool shadows) {
  const std::string dir = std::string(MOCAP_BINARY_DIR) + "/test_output/foreground_walk_" +
                          (shadows ? "shadows" : "no_shadows");
  if (!std::filesystem::exists(dir + "/sequence.json")) {
    SynthOptions o;
    o.frames = 1;
    o.seed = 3;
    o.shadows = shadows;
    SynthesizeInPlace(model, o, dir, nullptr, {},
                      [&dir] { return std::filesystem::exists(dir + "/sequence.json"); });
  }
  return dir;
}

class ForegroundOnSyntheticFrame : public ::testing::TestWithParam<const char*> {
 protected:
  static void SetUpTestSuite() {
    registry_ = testing::BuildTreeRegistry().release();
    const Json empty = Json::object();
    model_ = registry_->CreateModel("cone_body", ConfigNode(empty, "/m"), "/t");
    shadowed_ = new SequenceReader(Walk(*model_, true));
    plain_ = new SequenceReader(Walk(*model_, false));
  }
  static void TearDownTestSuite() {
    delete shadowed_;
    delete plain_;
    model_.reset();
    delete registry_;
  }

  std::shared_ptr<Likelihood> Make(const Json& options) const {
    return registry_->CreateLikelihood(GetParam(), ConfigNode(options, "/likelihood/options"),
                                       "/t");
  }
  // The foreground of every camera of frame 0 of `seq`, with `masks` (may be empty).
  std::vector<cv::Mat> Foregrounds(const Json& options, const SequenceReader& seq,
                                   const std::vector<cv::Mat>& masks = {}) const {
    std::shared_ptr<Likelihood> l = Make(options);
    SequenceInput sequence;
    sequence.cameras = seq.cameras();
    sequence.backgrounds = seq.Backgrounds();
    sequence.masks = masks;
    FrameInput frame;
    frame.images = seq.Images(0);
    l->PrepareSequence(sequence, *model_);
    l->PrepareFrame(frame, seq.states()[0]);
    std::vector<cv::Mat> out;
    for (size_t c = 0; c < sequence.cameras.size(); ++c) {
      out.push_back(l->Observation(static_cast<int>(c)).foreground.clone());
    }
    return out;
  }
  std::string ErrorOf(const Json& options) const {
    return testing::ErrorOf([&] { Make(options); });
  }

  static PluginRegistry* registry_;
  static std::shared_ptr<BodyModel> model_;
  static SequenceReader* shadowed_;
  static SequenceReader* plain_;
};
PluginRegistry* ForegroundOnSyntheticFrame::registry_ = nullptr;
std::shared_ptr<BodyModel> ForegroundOnSyntheticFrame::model_;
SequenceReader* ForegroundOnSyntheticFrame::shadowed_ = nullptr;
SequenceReader* ForegroundOnSyntheticFrame::plain_ = nullptr;

// The acceptance test of issue 12: a shadow cast on the floor is not foreground.
TEST_P(ForegroundOnSyntheticFrame, FloorShadowIsForegroundOnlyWhenKept) {
  const std::vector<cv::Mat> kept = Foregrounds(Json::object(), *shadowed_);
  const std::vector<cv::Mat> suppressed =
      Foregrounds({{"foreground_shadows", "suppress"}}, *shadowed_);
  const std::vector<cv::Mat> person = Foregrounds(Json::object(), *plain_);
  int shadow_area = 0, kept_shadow = 0, suppressed_shadow = 0, person_area = 0, person_kept = 0;
  for (size_t c = 0; c < kept.size(); ++c) {
    // The shadow: where the two renderings differ (by 3 grey levels or more; noise is shared).
    cv::Mat diff;
    cv::absdiff(shadowed_->Image(0, static_cast<int>(c)), plain_->Image(0, static_cast<int>(c)),
                diff);
    cv::Mat shadow;
    cv::transform(diff, shadow, cv::Matx13f(1, 1, 1));  // any channel
    shadow = shadow >= 3;
    // Beside the person the closing may join a shadow pixel to it: only those 4 px away count.
    cv::Mat near;
    cv::dilate(person[c], near, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(9, 9)));
    shadow &= ~near;
    shadow_area += cv::countNonZero(shadow);
    kept_shadow += cv::countNonZero(kept[c] & shadow);
    suppressed_shadow += cv::countNonZero(suppressed[c] & shadow);
    person_area += cv::countNonZero(person[c]);
    person_kept += cv::countNonZero(suppressed[c] & person[c]);
  }
  ASSERT_GT(shadow_area, 1000);
  std::cout << GetParam() << ": shadow " << shadow_area << " px, kept " << kept_shadow
            << ", suppressed " << suppressed_shadow << "; person " << person_area << " px, "
            << person_kept << " with suppression\n";
  EXPECT_GT(kept_shadow, shadow_area / 10) << kept_shadow << " of " << shadow_area;
  EXPECT_LT(suppressed_shadow, shadow_area / 100) << suppressed_shadow << " of " << shadow_area;
  // The person stays: at least 90 % of the shadow-free rendering's foreground.
  EXPECT_GT(person_kept, person_area * 9 / 10) << person_kept << " of " << person_area;
}

// An ignore mask over the upper half of camera 0's person: none of it is foreground there, the
// rest is as without the mask; cameras without a mask (empty) are untouched.
TEST_P(ForegroundOnSyntheticFrame, MaskedPixelsAreNeverForeground) {
  const std::vector<cv::Mat> free = Foregrounds(Json::object(), *plain_);
  const cv::Rect box = cv::boundingRect(free[0]);
  ASSERT_GT(box.area(), 0);
  std::vector<cv::Mat> masks(free.size());
  masks[0] = cv::Mat::zeros(free[0].size(), CV_8U);
  masks[0](cv::Rect(0, 0, free[0].cols, box.y + box.height / 2)).setTo(255);
  ASSERT_GT(cv::countNonZero(free[0] & masks[0]), 500);
  const std::vector<cv::Mat> masked = Foregrounds(Json::object(), *plain_, masks);
  EXPECT_EQ(cv::countNonZero(masked[0] & masks[0]), 0);
  EXPECT_GT(cv::countNonZero(masked[0]), cv::countNonZero(free[0] & ~masks[0]) * 9 / 10);
  for (size_t c = 1; c < free.size(); ++c) {
    EXPECT_EQ(cv::norm(masked[c], free[c], cv::NORM_INF), 0.0) << c;
  }
  // A mask of the wrong size is refused.
  masks[0] = cv::Mat::zeros(10, 10, CV_8U);
  EXPECT_NE(testing::ErrorOf([&] { Foregrounds(Json::object(), *plain_, masks); }), "");
}

TEST_P(ForegroundOnSyntheticFrame, ShadowOptionsAreCheckedAndNamed) {
  EXPECT_EQ(ErrorOf({{"foreground_shadows", "suppress"},
                     {"foreground_shadow_alpha_low", 0.4},
                     {"foreground_highlight_alpha_high", 1.3},
                     {"foreground_chroma_threshold", 6}}),
            "");
  EXPECT_EQ(
      ErrorOf({{"foreground_shadows", "drop"}}).rfind("/likelihood/options/foreground_shadows", 0),
      0u);
  // Thresholds without suppression would be silent no-ops.
  const std::string e = ErrorOf({{"foreground_chroma_threshold", 6}});
  EXPECT_EQ(e.rfind("/likelihood/options/foreground_chroma_threshold", 0), 0u) << e;
  EXPECT_NE(e.find("suppress"), std::string::npos) << e;
  // The defaults the help names are the defaults.
  const std::vector<cv::Mat> a = Foregrounds({{"foreground_shadows", "suppress"}}, *shadowed_);
  const std::vector<cv::Mat> b = Foregrounds({{"foreground_shadows", "suppress"},
                                              {"foreground_shadow_alpha_low", 0.5},
                                              {"foreground_highlight_alpha_high", 1.2},
                                              {"foreground_chroma_threshold", 8}},
                                             *shadowed_);
  for (size_t c = 0; c < a.size(); ++c) EXPECT_EQ(cv::norm(a[c], b[c], cv::NORM_INF), 0.0) << c;
  EXPECT_EQ(ErrorOf({{"foreground_shadows", "suppress"}, {"foreground_shadow_alpha_low", 1.0}})
                .rfind("/likelihood/options/foreground_shadow_alpha_low", 0),
            0u);
}

INSTANTIATE_TEST_SUITE_P(EveryLikelihood, ForegroundOnSyntheticFrame,
                         ::testing::Values("appearance", "ocm", "silhouette"));

}  // namespace
}  // namespace mocap
