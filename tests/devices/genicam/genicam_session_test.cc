// A tuning session through the real GigE Vision stack (virtual_genicam_rig.h:
// the small board's virtual rig as the optics, GVCP and GVSP on loopback, the
// GenICam camera software-triggered in the projector-camera rig). The same
// session on the same virtual rig directly must learn alike. They cannot
// match bit for bit: the rig's set-up (latency flashes) makes extra
// captures, which draw from the virtual rig's noise stream, so the two
// sessions see different camera noise. A camera that vanishes for a few
// seconds mid-session is opened again and the session goes on.
#include <gtest/gtest.h>

#include <chrono>
#include <functional>
#include <thread>

#include "../small_board.h"
#include "sltune/core/tuning.h"
#include "sltune/devices/hw/projector_camera_rig.h"
#include "sltune/devices/imaging_adapter.h"
#include "virtual_genicam_rig.h"

namespace sltune::devices::hw {
namespace {

core::SessionSpec ShortSpec() {
  core::SessionSpec spec;
  spec.decoder = core::DecoderSpec{core::DecoderKind::kZncc, 1};
  spec.optimizer.learning_rate = 0.01;
  spec.iterations = 40;
  spec.eval_interval = 39;
  spec.minibatch_fraction = 0.3;
  return spec;
}

struct Outcome {
  double first_exact = 0, last_exact = 0;
  long long captures = 0;
};

Outcome RunSession(Rig& rig, const std::function<void(const core::IterationReport&)>& each = nullptr) {
  Outcome out;
  EXPECT_TRUE(rig.Acquire("session").ok());
  RigImagingSystem system(rig, "session");
  auto job = core::TuningJob::Create(ShortSpec(), system);
  EXPECT_TRUE(job.ok()) << job.status().ToString();
  if (!job.ok()) return out;
  std::vector<core::IterationReport> reports;
  (*job)->SetCallback([&](const core::IterationReport& r) {
    if (r.has_metrics) reports.push_back(r);
    if (each) each(r);
  });
  const core::Status ran = (*job)->Run();
  EXPECT_TRUE(ran.ok()) << ran.ToString();
  EXPECT_GE(reports.size(), 2u);
  if (reports.size() >= 2) {
    out.first_exact = reports.front().heldout.exact;
    out.last_exact = reports.back().heldout.exact;
  }
  out.captures = system.captures();
  EXPECT_TRUE(rig.Release("session").ok());
  return out;
}

// The session on the virtual rig directly, the yardstick of both tests: run
// once per test process (the same seed gives the same outcome each time).
const Outcome& OnTheVirtualRig() {
  static const Outcome outcome = [] {
    auto direct = SmallBoard();
    EXPECT_NE(direct, nullptr);
    return direct ? RunSession(*direct) : Outcome{};
  }();
  return outcome;
}

TEST(GenicamSession, TunesThroughGigEVisionAsOnTheVirtualRigDirectly) {
  const Outcome& on_rig = OnTheVirtualRig();

  auto made = testing::MakeVirtualGenicamRig(SmallBoard());
  ASSERT_TRUE(made.ok()) << made.status().ToString();
  Rig* rig = &*(*made)->rig;
  const Outcome through = RunSession(*rig);
  auto stats = ProjectorCameraRigStatsOf(*rig);
  ASSERT_TRUE(stats.ok());
  std::printf("[genicam session] direct: held-out exact %.3f -> %.3f, %lld captures; through GigE Vision: "
              "%.3f -> %.3f, %lld captures (%s)\n",
              on_rig.first_exact, on_rig.last_exact, on_rig.captures, through.first_exact, through.last_exact,
              through.captures, stats->ToString().c_str());
  EXPECT_EQ(stats->latency_frames, 0);
  EXPECT_EQ(through.captures, on_rig.captures);
  EXPECT_EQ(rig->capture_stats().frames, through.captures);
  EXPECT_EQ(stats->dropped_frames, 0);
  // The same optics and the same patterns' start: the same first score up to noise, and both learn.
  EXPECT_NEAR(through.first_exact, on_rig.first_exact, 0.05);
  EXPECT_GT(through.last_exact, through.first_exact);
  EXPECT_NEAR(through.last_exact, on_rig.last_exact, 0.05);
}

TEST(GenicamSession, ACameraGoneForSecondsMidSessionIsOpenedAgainAndTheSessionGoesOn) {
  const Outcome& on_rig = OnTheVirtualRig();

  auto made = testing::MakeVirtualGenicamRig(SmallBoard());
  ASSERT_TRUE(made.ok()) << made.status().ToString();
  Rig* rig = &*(*made)->rig;
  testing::InProcessFakeCamera* camera = (*made)->fake.get();
  std::thread comes_back;
  const Outcome through = RunSession(*rig, [&](const core::IterationReport& report) {
    if (report.iteration != 10) return;
    camera->Vanish();  // between iterations: the next capture's first grab finds it gone
    comes_back = std::thread([camera] {
      std::this_thread::sleep_for(std::chrono::seconds(3));
      EXPECT_TRUE(camera->Return().ok());
    });
  });
  ASSERT_TRUE(comes_back.joinable()) << "the session never reached iteration 10";
  comes_back.join();
  std::printf("[genicam session, camera gone 3 s at iteration 10] direct: %.3f -> %.3f, %lld captures; through "
              "GigE Vision: %.3f -> %.3f, %lld captures\n",
              on_rig.first_exact, on_rig.last_exact, on_rig.captures, through.first_exact, through.last_exact,
              through.captures);
  // RunSession asserted the run OK: nothing failed. Every capture was made once, and it learned as directly.
  EXPECT_EQ(through.captures, on_rig.captures);
  EXPECT_EQ(rig->capture_stats().frames, through.captures);
  EXPECT_EQ(rig->capture_stats().reconnects, 1) << "counted, for the session's warning";
  EXPECT_NEAR(through.last_exact, on_rig.last_exact, 0.05);
}

}  // namespace
}  // namespace sltune::devices::hw
