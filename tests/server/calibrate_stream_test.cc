// The Calibrate stream (calibrate_stream.h) on a fake manager: events arrive
// in order and the stream ends with the job's status; a client that goes away
// cancels the job; a second calibration waits, a third is refused.
#include <gtest/gtest.h>

#include <chrono>
#include <thread>

#include "tuner_server.h"
#include "tuner_service_test_util.h"

namespace sltune::server {
namespace {

class CalibrateStreamTest : public FakeManagerServiceTest {
 protected:
  void TearDown() override { manager_.hold_calibration_ = false; }
};

TEST_F(CalibrateStreamTest, StreamsTheEventsInOrderThenTheResult) {
  manager_.calibration_events_ = 40;
  grpc::ClientContext context;
  v1::CalibrateRequest request;
  request.set_rig("sim:board");
  auto reader = stub_->Calibrate(&context, request);
  v1::CalibrationEvent event;
  int progress = 0, results = 0;
  while (reader->Read(&event)) {
    if (event.has_progress()) {
      EXPECT_EQ(event.progress().pose(), progress);
      ++progress;
    }
    if (event.has_result()) {
      ++results;
      EXPECT_EQ(progress, 40) << "the result comes last";
    }
  }
  EXPECT_TRUE(reader->Finish().ok());
  EXPECT_EQ(progress, 40);
  EXPECT_EQ(results, 1);
}

TEST_F(CalibrateStreamTest, ErrorsEndTheStreamWithTheirStatus) {
  grpc::ClientContext context;
  v1::CalibrateRequest request;
  request.set_rig("sim:nowhere");
  auto reader = stub_->Calibrate(&context, request);
  v1::CalibrationEvent event;
  while (reader->Read(&event)) {
  }
  EXPECT_EQ(reader->Finish().error_code(), grpc::StatusCode::NOT_FOUND);
  grpc::ClientContext no_rig_context;
  auto no_rig = stub_->Calibrate(&no_rig_context, v1::CalibrateRequest());
  while (no_rig->Read(&event)) {
  }
  const grpc::Status status = no_rig->Finish();
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("rig"), std::string::npos) << status.error_message();
}

TEST_F(CalibrateStreamTest, AClientThatGoesAwayCancelsTheJob) {
  manager_.calibration_events_ = 2;
  manager_.hold_calibration_ = true;
  {
    grpc::ClientContext context;
    v1::CalibrateRequest request;
    request.set_rig("sim:board");
    auto reader = stub_->Calibrate(&context, request);
    v1::CalibrationEvent event;
    ASSERT_TRUE(reader->Read(&event));  // the job runs
    context.TryCancel();
    while (reader->Read(&event)) {
    }
    EXPECT_EQ(reader->Finish().error_code(), grpc::StatusCode::CANCELLED);
  }
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (!manager_.calibration_saw_cancel_.load() && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  EXPECT_TRUE(manager_.calibration_saw_cancel_.load()) << "the job never saw the cancellation";
}

TEST_F(CalibrateStreamTest, OneRunsOneWaitsTheNextIsRefused) {
  manager_.calibration_events_ = 1;
  manager_.hold_calibration_ = true;
  v1::CalibrateRequest request;
  request.set_rig("sim:board");
  grpc::ClientContext first_context, second_context, third_context;
  auto first = stub_->Calibrate(&first_context, request);
  v1::CalibrationEvent event;
  ASSERT_TRUE(first->Read(&event));  // running
  auto second = stub_->Calibrate(&second_context, request);
  // The second is queued before the third arrives: its headers come when it
  // starts, so wait until the service has taken it (a short settle).
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  auto third = stub_->Calibrate(&third_context, request);
  while (third->Read(&event)) {
  }
  const grpc::Status refused = third->Finish();
  EXPECT_EQ(refused.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << refused.error_message();
  manager_.hold_calibration_ = false;
  while (first->Read(&event)) {
  }
  EXPECT_TRUE(first->Finish().ok());
  while (second->Read(&event)) {
  }
  EXPECT_TRUE(second->Finish().ok());
}

}  // namespace
}  // namespace sltune::server
