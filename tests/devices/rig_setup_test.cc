// Set-up operations of the Rig interface (rig.h, setup_frame.h,
// exposure_search.h) on the virtual rig: the state machine, frames rendered
// and seen, the exposure knob and its bad values, the exposure search, and
// captures untouched by any of it.
#include <gtest/gtest.h>

#include <cmath>
#include <numeric>

#include "small_board.h"
#include "sltune/core/frame_stats.h"
#include "sltune/devices/exposure_search.h"
#include "sltune/devices/setup_frame.h"
#include "sltune/devices/setup_preview.h"

namespace sltune::devices {
namespace rig_setup_test {
namespace {

using core::StatusCode;

bool Has(const core::Status& status, const std::string& part) {
  return status.message().find(part) != std::string::npos;
}

double Mean(const CameraImage& image) {
  return std::accumulate(image.pixels.begin(), image.pixels.end(), 0.0) / static_cast<double>(image.pixels.size());
}

SetupFrame Frame(SetupFrameKind kind) {
  SetupFrame frame;
  frame.kind = kind;
  return frame;
}

std::unique_ptr<Rig> SmallBoardWith(const std::function<void(nlohmann::json&)>& edit) {
  nlohmann::json json = sltune::testing::SmallBoardScene();
  edit(json);
  auto scene = sim::ParseScene(json.dump(), "the small board");
  if (!scene.ok()) return nullptr;
  auto rig = sim::CreateVirtualRig(*scene, "sim:edited-board");
  return rig.ok() ? std::move(*rig) : nullptr;
}

TEST(RigSetupTest, NeedsTheRigHeldByTheCaller) {
  auto rig = SmallBoard();
  ASSERT_TRUE(rig);
  EXPECT_TRUE(rig->Describe().supports_setup_frames);
  EXPECT_TRUE(rig->Describe().supports_exposure);
  EXPECT_EQ(rig->Show("me", SetupFrame{}).code(), StatusCode::kFailedPrecondition);
  EXPECT_EQ(rig->Grab("me").status().code(), StatusCode::kFailedPrecondition);
  ASSERT_TRUE(rig->Acquire("me").ok());
  const core::Status other = rig->Show("you", SetupFrame{});
  EXPECT_EQ(other.code(), StatusCode::kFailedPrecondition);
  EXPECT_TRUE(Has(other, "held by 'me'")) << other.message();
  EXPECT_EQ(rig->SetExposure("you", 1000).code(), StatusCode::kFailedPrecondition);
  EXPECT_TRUE(rig->Show("me", SetupFrame{}).ok());
  EXPECT_EQ(rig->state(), RigState::kAcquired);
  EXPECT_TRUE(rig->Release("me").ok());
}

TEST(RigSetupTest, WhiteIsBrighterThanBlackAndGreyBetween) {
  auto rig = SmallBoard();
  ASSERT_TRUE(rig && rig->Acquire("me").ok());
  auto seen = [&](const SetupFrame& frame) {
    EXPECT_TRUE(rig->Show("me", frame).ok());
    auto image = rig->Grab("me");
    EXPECT_TRUE(image.ok()) << image.status().ToString();
    return image.ok() ? Mean(*image) : -1.0;
  };
  const double white = seen(Frame(SetupFrameKind::kWhite)), black = seen(Frame(SetupFrameKind::kBlack));
  SetupFrame grey = Frame(SetupFrameKind::kGray);
  grey.level = 0.5;
  const double middle = seen(grey);
  EXPECT_GT(white, black + 0.2) << white << " vs " << black;
  EXPECT_GT(middle, black);
  EXPECT_LT(middle, white);
  // Preview grabs are not captures: the counters stay at 0.
  EXPECT_EQ(rig->capture_stats().frames, 0);
}

TEST(RigSetupTest, BadFramesAreRefusedNamingTheField) {
  auto rig = SmallBoard();
  ASSERT_TRUE(rig && rig->Acquire("me").ok());
  SetupFrame grey = Frame(SetupFrameKind::kGray);
  grey.level = 1.5;
  const core::Status level = rig->Show("me", grey);
  EXPECT_EQ(level.code(), StatusCode::kInvalidArgument);
  EXPECT_TRUE(Has(level, "frame.level must be in [0, 1], got 1.5")) << level.message();
  SetupFrame checker = Frame(SetupFrameKind::kChecker);
  checker.square = 1;
  EXPECT_TRUE(Has(rig->Show("me", checker), "frame.square must be in [2, 1024]"));
  SetupFrame pattern = Frame(SetupFrameKind::kPattern);
  pattern.pattern.assign(10, 0.5f);
  const core::Status length = rig->Show("me", pattern);
  EXPECT_TRUE(Has(length, "frame.pattern must have N = 256 values")) << length.message();
  pattern.pattern.assign(256, 0.5f);
  pattern.pattern[7] = NAN;
  EXPECT_TRUE(Has(rig->Show("me", pattern), "frame.pattern column 7"));
}

TEST(RigSetupTest, FramesRenderAsDescribed) {
  SetupFrame checker = Frame(SetupFrameKind::kChecker);
  checker.square = 4;
  const std::vector<float> image = RenderSetupFrame(checker, 16, 8);
  EXPECT_EQ(image[0], 1.0f);
  EXPECT_EQ(image[4], 0.0f);
  EXPECT_EQ(image[4 * 16], 0.0f);
  EXPECT_EQ(image[4 * 16 + 4], 1.0f);
  SetupFrame ramp = Frame(SetupFrameKind::kRows);
  const std::vector<float> rows = RenderSetupFrame(ramp, 4, 5);
  EXPECT_EQ(rows[0], 0.0f);
  EXPECT_EQ(rows[4 * 4 + 3], 1.0f);
  EXPECT_EQ(rows[2 * 4 + 1], 0.5f);
  SetupFrame stripes = Frame(SetupFrameKind::kColumns);
  stripes.stripes = 2;
  const auto line = SetupFrameAsLine(stripes, 8, 3);
  ASSERT_TRUE(line.has_value());
  EXPECT_EQ(line->axis, PatternAxis::kColumns);
  EXPECT_EQ(line->values, (std::vector<float>{1, 1, 0, 0, 1, 1, 0, 0}));
  EXPECT_FALSE(SetupFrameAsLine(checker, 8, 3).has_value());
}

TEST(RigSetupTest, FocusIsHigherWithASharpProjector) {
  auto focus_of = [](double defocus) {
    auto rig = SmallBoardWith([&](nlohmann::json& scene) { scene["projector"]["defocus"] = defocus; });
    EXPECT_TRUE(rig && rig->Acquire("me").ok());
    SetupFrame checker = Frame(SetupFrameKind::kChecker);
    checker.square = 16;
    EXPECT_TRUE(rig->Show("me", checker).ok());
    auto image = rig->Grab("me");
    EXPECT_TRUE(image.ok());
    auto stats = core::ComputeFrameStats(image->width, image->height, image->bit_depth, image->pixels);
    EXPECT_TRUE(stats.ok());
    return stats->focus;
  };
  const double sharp = focus_of(0.0), blurred = focus_of(4.0);
  EXPECT_GT(sharp, 1.5 * blurred) << sharp << " vs " << blurred;
}

TEST(RigSetupTest, ExposureScalesTheLightAndRefusesBadValues) {
  auto rig = SmallBoard();
  ASSERT_TRUE(rig && rig->Acquire("me").ok());
  auto now = rig->Exposure("me");
  ASSERT_TRUE(now.ok());
  EXPECT_EQ(now->value_us, 10000);  // the small board's camera.exposure 1
  EXPECT_LT(now->min_us, now->value_us);
  EXPECT_GT(now->max_us, now->value_us);
  EXPECT_TRUE(Has(core::Status(core::StatusCode::kOk, now->keep), "\"exposure\": 1}")) << now->keep;
  ASSERT_TRUE(rig->Show("me", Frame(SetupFrameKind::kGray)).ok());
  auto base = rig->Grab("me");
  ASSERT_TRUE(rig->SetExposure("me", 5000).ok());
  auto half = rig->Grab("me");
  ASSERT_TRUE(base.ok() && half.ok());
  EXPECT_NEAR(Mean(*half) / Mean(*base), 0.5, 0.05);
  EXPECT_EQ(rig->Exposure("me")->value_us, 5000);
  EXPECT_TRUE(Has(core::Status(core::StatusCode::kOk, rig->Exposure("me")->keep), "\"exposure\": 0.5}"));

  for (double bad : {-1.0, 0.0, static_cast<double>(NAN), static_cast<double>(INFINITY)}) {
    const core::Status refused = rig->SetExposure("me", bad);
    EXPECT_EQ(refused.code(), StatusCode::kInvalidArgument) << bad;
    EXPECT_TRUE(Has(refused, "exposure_us must be in (0, 1e+09]")) << refused.message();
  }
  const core::Status beyond = rig->SetExposure("me", now->max_us * 2);
  EXPECT_EQ(beyond.code(), StatusCode::kInvalidArgument);
  EXPECT_TRUE(Has(beyond, "the camera's range")) << beyond.message();
}

TEST(RigSetupTest, CapturesAreUnchangedByPreviewsAndByTheDefaultExposure) {
  core::PatternSet patterns(2, 256, 0.25f);
  for (int n = 0; n < 256; ++n) patterns.at(1, n) = static_cast<float>(n) / 255.0f;
  auto plain = SmallBoard();
  ASSERT_TRUE(plain && plain->Acquire("me").ok());
  auto expected = plain->Capture("me", patterns);
  ASSERT_TRUE(expected.ok());

  auto previewed = SmallBoard();
  ASSERT_TRUE(previewed && previewed->Acquire("me").ok());
  ASSERT_TRUE(previewed->Show("me", Frame(SetupFrameKind::kChecker)).ok());
  ASSERT_TRUE(previewed->Grab("me").ok());
  ASSERT_TRUE(previewed->SetExposure("me", 20000).ok());
  ASSERT_TRUE(previewed->SetExposure("me", 10000).ok());  // back to the scene's: bit for bit
  auto seen = previewed->Capture("me", patterns);
  ASSERT_TRUE(seen.ok());
  ASSERT_EQ(seen->size(), expected->size());
  for (std::size_t k = 0; k < seen->size(); ++k) EXPECT_EQ((*seen)[k].pixels, (*expected)[k].pixels) << "pattern " << k;
}

TEST(RigSetupTest, TheExposureSearchMeetsItsTargetFromAboveAndBelow) {
  for (double start : {1000.0, 10000.0, 400000.0}) {
    SCOPED_TRACE("from " + std::to_string(start) + " us");
    auto rig = SmallBoard();
    ASSERT_TRUE(rig && rig->Acquire("me").ok());
    ASSERT_TRUE(rig->SetExposure("me", start).ok());
    auto found = FindExposure(*rig, "me");
    ASSERT_TRUE(found.ok()) << found.status().ToString();
    EXPECT_TRUE(ExposureOnTarget(found->stats.white_level, found->stats.saturated_fraction));
    EXPECT_GE(found->stats.white_level, core::kExposureTargetLow);
    EXPECT_LE(found->stats.white_level, core::kExposureTargetHigh);
    EXPECT_LT(found->stats.saturated_fraction, core::kExposureMaxSaturated);
    EXPECT_EQ(found->setting.value_us, found->steps.back().exposure_us);
    EXPECT_EQ(rig->Exposure("me")->value_us, found->setting.value_us);  // left set
    EXPECT_LE(found->steps.size(), static_cast<std::size_t>(core::kDefaultExposureSteps));
  }
  auto rig = SmallBoard();
  ASSERT_TRUE(rig && rig->Acquire("me").ok());
  ExposureSearchOptions none;
  none.max_steps = 0;
  const auto refused = FindExposure(*rig, "me", none);
  EXPECT_EQ(refused.status().code(), StatusCode::kInvalidArgument);
  EXPECT_TRUE(Has(refused.status(), "max_steps must be in [1, 40], got 0"));
  ExposureSearchOptions one;
  one.max_steps = 1;
  ASSERT_TRUE(rig->SetExposure("me", 500).ok());  // far too dark for one step
  const auto short_search = FindExposure(*rig, "me", one);
  EXPECT_EQ(short_search.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_TRUE(Has(short_search.status(), "in 1 steps")) << short_search.status().message();
}

TEST(RigSetupTest, ThePreviewPngMarksSaturatedPixels) {
  CameraImage image;
  image.width = 3;
  image.height = 1;
  image.pixels = {0.5f, 1.0f, NAN};
  auto png = PreviewPng(image);
  ASSERT_TRUE(png.ok());
  EXPECT_EQ(png->substr(1, 3), "PNG");
  image.pixels.pop_back();
  EXPECT_EQ(PreviewPng(image).status().code(), StatusCode::kInvalidArgument);
}

// A rig that shows nothing: every set-up call refused, naming it.
class NoSetupRig final : public Rig {
 protected:
  RigDescription DoDescribe() const override {
    RigDescription d;
    d.spec = "test:no-setup";
    d.projector_columns = 16;
    d.projector_rows = 8;
    return d;
  }
  core::StatusOr<std::vector<CameraImage>> DoCapture(const core::PatternSet&, const CaptureOptions&) override {
    return std::vector<CameraImage>{};
  }
};

TEST(RigSetupTest, ARigWithoutTheCapabilitySaysSo) {
  NoSetupRig rig;
  ASSERT_TRUE(rig.Acquire("me").ok());
  const core::Status show = rig.Show("me", SetupFrame{});
  EXPECT_EQ(show.code(), StatusCode::kFailedPrecondition);
  EXPECT_TRUE(Has(show, "test:no-setup")) << show.message();
  EXPECT_TRUE(Has(show, "supports_setup_frames = false")) << show.message();
  EXPECT_TRUE(Has(rig.Exposure("me").status(), "supports_exposure = false"));
  EXPECT_EQ(rig.SetExposure("me", 1000).code(), StatusCode::kFailedPrecondition);
}

}  // namespace
}  // namespace rig_setup_test
}  // namespace sltune::devices
