// A real session through the daemon's engine runs every matrix product with
// flush-to-zero and denormals-are-zero, and none of them meets a subnormal
// (issue 13; docs/numerics.md, "Subnormals"). The test program itself never
// sets the modes: the session's worker thread, the virtual rig's parallel
// loops and core's entry points must.
#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <thread>

#include "gemm.h"
#include "sltune/core/float_environment.h"
#include "sltune/server/session_manager.h"
#include "small_sessions.h"

namespace sltune::server {
namespace {

std::atomic<long long> products{0}, unflushed_products{0}, subnormal_results{0};

void CountProducts(const core::internal::GemmCall& call) {
  ++products;
  if (!core::DenormalsFlushed()) ++unflushed_products;
  long long subnormal = 0;
  for (int r = 0; r < call.m; ++r)
    for (int c = 0; c < call.n; ++c)
      subnormal +=
          std::fpclassify(call.c[static_cast<std::size_t>(r) * call.ldc + c]) == FP_SUBNORMAL;
  subnormal_results += subnormal;
}

TEST(SessionDenormals, EveryProductOfASessionRunsFlushedAndMeetsNoSubnormal) {
  if (!core::CanFlushDenormals()) GTEST_SKIP() << "this platform has no flush-to-zero mode";
  core::KeepDenormals();  // as a test program's threads start: the daemon's code must set them
  const sltune::testing::TempDir dir("sltune-denormals");
  {
    DaemonOptions options;
    options.state_dir = dir.path() / "state";
    options.scene_dirs = test_sessions::TestSceneDirs();
    auto manager = SessionManager::Open(options);
    ASSERT_TRUE(manager.ok()) << manager.status().ToString();
    v1::CreateSessionRequest request;
    request.set_rig(test_sessions::SmallBoardSpec());
    *request.mutable_spec() = test_sessions::TinyManagerSpec(8);
    request.mutable_spec()->set_tau(1000);
    request.set_start(true);
    core::internal::SetGemmProbe(&CountProducts);
    auto created = (*manager)->Create(request);
    ASSERT_TRUE(created.ok()) << created.status().ToString();
    const v1::Session session = test_sessions::WaitForSession(
        **manager, created->id(),
        [](const v1::Session& s) {
          return s.state() == v1::SESSION_STATE_FINISHED || s.state() == v1::SESSION_STATE_FAILED;
        },
        "the session to end");
    core::internal::SetGemmProbe(nullptr);
    ASSERT_EQ(session.state(), v1::SESSION_STATE_FINISHED) << session.error();
  }
  EXPECT_GT(products.load(), 8);
  EXPECT_EQ(unflushed_products.load(), 0);
  EXPECT_EQ(subnormal_results.load(), 0);
  EXPECT_FALSE(core::DenormalsFlushed()) << "the test's own thread is left as it was";
}

}  // namespace
}  // namespace sltune::server
