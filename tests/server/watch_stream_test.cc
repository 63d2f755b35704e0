// The WatchSession stream (watch_reactor.h) on a fake manager: every event in
// order, coalescing for a slow watcher, cancellation and cleanup (a client
// that cancels, one that vanishes, many that cancel at random moments), and
// the daemon's shutdown with streams open.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <memory>
#include <mutex>
#include <random>
#include <thread>
#include <vector>

#include "event_queue.h"
#include "tuner_server.h"
#include "tuner_service_test_util.h"

namespace sltune::server {
namespace {

v1::SessionEvent IterationEvent(int iteration) {
  v1::SessionEvent event;
  event.set_live(true);
  event.set_sequence(iteration + 1);
  event.mutable_iteration()->set_iteration(iteration);
  return event;
}

using WatchStreamTest = FakeManagerServiceTest;

TEST_F(WatchStreamTest, WatchDeliversEveryEventInOrderThenFinishesOk) {
  const std::string id = CreateFakeSession();
  grpc::ClientContext context;
  v1::WatchSessionRequest request;
  request.set_session_id(id);
  request.set_max_queue(65536);  // no coalescing: every event must arrive
  auto reader = stub_->WatchSession(&context, request);
  reader->WaitForInitialMetadata();  // sent once the watch is registered, before any event
  EXPECT_EQ(manager_.last_watch_request().session_id(), id);
  auto queue = manager_.WatchQueue(0);
  ASSERT_NE(queue, nullptr);

  // Bursts and pauses, so that events arrive both while a write is in flight
  // (the notify leaves a note) and while the stream is idle (a pump is posted).
  constexpr int kEvents = 2000;
  std::thread producer([&] {
    for (int i = 0; i < kEvents; ++i) {
      queue->Push(IterationEvent(i));
      if (i % 100 == 0) std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    queue->Finish();
  });
  int next = 0;
  v1::SessionEvent event;
  while (reader->Read(&event)) {
    ASSERT_EQ(event.iteration().iteration(), next);
    EXPECT_EQ(event.coalesced(), 0);
    ++next;
  }
  producer.join();
  EXPECT_EQ(next, kEvents);
  const grpc::Status status = reader->Finish();
  EXPECT_TRUE(status.ok()) << status.error_message();
  EXPECT_TRUE(testing::Eventually([&] { return server_->service().open_watch_streams() == 0; }));
}

TEST_F(WatchStreamTest, ASlowWatcherGetsCoalescedEventsAndNeverBlocksTheProducer) {
  const std::string id = CreateFakeSession();
  grpc::ClientContext context;
  v1::WatchSessionRequest request;
  request.set_session_id(id);
  request.set_max_queue(4);
  auto reader = stub_->WatchSession(&context, request);
  auto queue = manager_.WatchQueue(0);
  ASSERT_NE(queue, nullptr);
  // The client reads nothing while 5000 events are pushed: Push never waits.
  constexpr int kEvents = 5000;
  for (int i = 0; i < kEvents; ++i) queue->Push(IterationEvent(i));
  queue->Finish();
  std::int64_t seen = 0;
  int last = -1;
  v1::SessionEvent event;
  while (reader->Read(&event)) {
    EXPECT_GT(event.iteration().iteration(), last);
    last = event.iteration().iteration();
    seen += 1 + event.coalesced();
  }
  EXPECT_TRUE(reader->Finish().ok());
  EXPECT_EQ(last, kEvents - 1);  // the newest event is never the one dropped
  EXPECT_EQ(seen, kEvents);      // each dropped one is counted in `coalesced`
}

TEST_F(WatchStreamTest, ClientCancelCancelsTheQueueAndFreesTheStream) {
  const std::string id = CreateFakeSession();
  auto context = std::make_unique<grpc::ClientContext>();
  v1::WatchSessionRequest request;
  request.set_session_id(id);
  auto reader = stub_->WatchSession(context.get(), request);
  auto queue = manager_.WatchQueue(0);
  ASSERT_NE(queue, nullptr);
  queue->Push(IterationEvent(0));
  v1::SessionEvent event;
  ASSERT_TRUE(reader->Read(&event));
  EXPECT_EQ(server_->service().open_watch_streams(), 1);

  context->TryCancel();
  EXPECT_TRUE(testing::Eventually([&] { return queue->cancelled(); }));
  EXPECT_TRUE(testing::Eventually([&] { return server_->service().open_watch_streams() == 0; }));
  // The producer carries on unaffected: pushes into a cancelled queue are dropped.
  for (int i = 1; i < 100; ++i) queue->Push(IterationEvent(i));
  EXPECT_EQ(queue->size(), 0u);
  EXPECT_EQ(reader->Finish().error_code(), grpc::StatusCode::CANCELLED);
}

TEST_F(WatchStreamTest, AClientThatVanishesIsCleanedUp) {
  const std::string id = CreateFakeSession();
  std::shared_ptr<WatcherQueue> queue;
  {
    // Its own connection, dropped without a cancel: what a killed CLI does.
    grpc::ChannelArguments arguments;
    arguments.SetInt("grpc.use_local_subchannel_pool", 1);
    auto channel = grpc::CreateCustomChannel(server_->addresses().front(), grpc::InsecureChannelCredentials(),
                                             arguments);
    auto stub = v1::Tuner::NewStub(channel);
    grpc::ClientContext context;
    v1::WatchSessionRequest request;
    request.set_session_id(id);
    auto reader = stub->WatchSession(&context, request);
    queue = manager_.WatchQueue(0);
    ASSERT_NE(queue, nullptr);
    queue->Push(IterationEvent(0));
    v1::SessionEvent event;
    ASSERT_TRUE(reader->Read(&event));
    context.TryCancel();  // the reader must not outlive its context; the server sees a reset stream
  }
  EXPECT_TRUE(testing::Eventually([&] { return queue->cancelled(); }));
  EXPECT_TRUE(testing::Eventually([&] { return server_->service().open_watch_streams() == 0; }));
}

// The race a vanishing client met in CI, made certain: the owner of a stream
// (here Begin's first pump, which finds nothing to write) is about to let it
// go idle when the client's cancel lands. OnCancel sees the stream owned and
// leaves the finishing to the owner; if the owner let go regardless, nobody
// would finish the stream and the daemon's shutdown would wait for it forever.
class WatchStreamRace : public FakeManagerServiceTest {
 protected:
  ServerOptions Options() override {
    ServerOptions options = FakeManagerServiceTest::Options();
    options.service.watch_before_idle = [this] { CancelWhileOwned(); };
    return options;
  }
  void TearDown() override { server_.reset(); }  // the hook uses the members below

  // The hook: runs on the stream's owner, about to let the stream go idle.
  void CancelWhileOwned() {
    grpc::ClientContext* context = cancel_now_.exchange(nullptr);
    if (context == nullptr) return;
    // From a thread of its own: a client call made on this server thread would
    // not go out until the hook returns.
    canceller_ = std::thread([context] { context->TryCancel(); });
    // Until OnCancel has run (it cancels the queue), so that it finds the stream owned.
    const auto queue = manager_.WatchQueue(0);
    cancel_landed_ =
        queue != nullptr && testing::Eventually([&] { return queue->cancelled(); }, std::chrono::seconds(20));
    hook_done_ = true;
  }

  std::atomic<grpc::ClientContext*> cancel_now_{nullptr};
  std::atomic<bool> cancel_landed_{false};
  std::atomic<bool> hook_done_{false};
  std::thread canceller_;
};

TEST_F(WatchStreamRace, ACancelWhileTheOwnerGoesIdleStillFinishesTheStream) {
  const std::string id = CreateFakeSession();
  grpc::ClientContext context;
  cancel_now_ = &context;
  v1::WatchSessionRequest request;
  request.set_session_id(id);
  auto reader = stub_->WatchSession(&context, request);
  v1::SessionEvent event;
  while (reader->Read(&event)) {
  }
  EXPECT_EQ(reader->Finish().error_code(), grpc::StatusCode::CANCELLED);
  ASSERT_TRUE(testing::Eventually([&] { return hook_done_.load(); }));
  canceller_.join();
  EXPECT_TRUE(cancel_landed_) << "the cancel did not land while the stream was owned";
  // Without the fix the daemon's shutdown below would then wait forever: ctest's timeout ends it.
  EXPECT_TRUE(testing::Eventually([&] { return server_->service().open_watch_streams() == 0; },
                                  std::chrono::seconds(20)))
      << "a stream cancelled while owned was never finished";
}


// The race a vanishing client met in CI: a cancel that lands while the stream
// is owned (a write just done, the queue found empty) leaves the finishing to
// the owner, which must not let go without it. Each watcher here reads a few
// events, then cancels, while a producer pushes in bursts, so that cancels
// fall on every phase of the stream: idle, write in flight, pumping.
TEST_F(WatchStreamTest, WatchersCancellingAtRandomMomentsAreAllCleanedUp) {
  const std::string id = CreateFakeSession();
  constexpr int kWatchers = 64;
  std::atomic<bool> stop{false};
  std::vector<std::shared_ptr<WatcherQueue>> queues;
  std::mutex queues_mutex;
  std::thread producer([&] {
    int i = 0;
    while (!stop) {
      std::vector<std::shared_ptr<WatcherQueue>> now;
      {
        std::lock_guard lock(queues_mutex);
        now = queues;
      }
      for (auto& queue : now) queue->Push(IterationEvent(i));
      ++i;
      if (i % 3 == 0) std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
  });
  std::mt19937 random(7);
  for (int w = 0; w < kWatchers; ++w) {
    grpc::ClientContext context;
    v1::WatchSessionRequest request;
    request.set_session_id(id);
    auto reader = stub_->WatchSession(&context, request);
    auto queue = manager_.WatchQueue(static_cast<std::size_t>(w));
    ASSERT_NE(queue, nullptr);
    {
      std::lock_guard lock(queues_mutex);
      queues.push_back(queue);
    }
    const int reads = 1 + static_cast<int>(random() % 4);
    v1::SessionEvent event;
    for (int r = 0; r < reads; ++r) ASSERT_TRUE(reader->Read(&event));
    if (random() % 2) std::this_thread::sleep_for(std::chrono::microseconds(random() % 500));
    context.TryCancel();
    while (reader->Read(&event)) {
    }
    EXPECT_EQ(reader->Finish().error_code(), grpc::StatusCode::CANCELLED);
  }
  stop = true;
  producer.join();
  EXPECT_TRUE(testing::Eventually([&] { return server_->service().open_watch_streams() == 0; }))
      << server_->service().open_watch_streams() << " of " << kWatchers << " streams were never finished";
  for (auto& queue : queues) EXPECT_TRUE(queue->cancelled());
}

TEST_F(WatchStreamTest, ManyWatchersOfOneSessionEachGetTheirEvents) {
  const std::string id = CreateFakeSession();
  constexpr int kWatchers = 20;
  constexpr int kEvents = 200;
  std::vector<std::unique_ptr<grpc::ClientContext>> contexts;
  std::vector<std::unique_ptr<grpc::ClientReader<v1::SessionEvent>>> readers;
  for (int w = 0; w < kWatchers; ++w) {
    contexts.push_back(std::make_unique<grpc::ClientContext>());
    v1::WatchSessionRequest request;
    request.set_session_id(id);
    request.set_max_queue(65536);
    readers.push_back(stub_->WatchSession(contexts.back().get(), request));
  }
  std::vector<std::shared_ptr<WatcherQueue>> queues;
  for (int w = 0; w < kWatchers; ++w) queues.push_back(manager_.WatchQueue(static_cast<std::size_t>(w)));
  for (int i = 0; i < kEvents; ++i) {
    for (auto& queue : queues) queue->Push(IterationEvent(i));
  }
  for (auto& queue : queues) queue->Finish();
  std::vector<std::thread> threads;
  std::vector<int> counts(kWatchers, 0);
  for (int w = 0; w < kWatchers; ++w) {
    threads.emplace_back([&, w] {
      v1::SessionEvent event;
      while (readers[static_cast<std::size_t>(w)]->Read(&event)) ++counts[static_cast<std::size_t>(w)];
      EXPECT_TRUE(readers[static_cast<std::size_t>(w)]->Finish().ok());
    });
  }
  for (auto& thread : threads) thread.join();
  for (int w = 0; w < kWatchers; ++w) EXPECT_EQ(counts[static_cast<std::size_t>(w)], kEvents) << "watcher " << w;
  EXPECT_TRUE(testing::Eventually([&] { return server_->service().open_watch_streams() == 0; }));
}

TEST_F(WatchStreamTest, ShutdownRefusesNewCallsAndEndsStreamsWithUnavailable) {
  const std::string id = CreateFakeSession();
  grpc::ClientContext context;
  v1::WatchSessionRequest request;
  request.set_session_id(id);
  auto reader = stub_->WatchSession(&context, request);
  auto queue = manager_.WatchQueue(0);
  ASSERT_NE(queue, nullptr);

  server_->BeginShutdown();
  EXPECT_EQ(testing::HealthStatus(channel_, ""), 2);  // NOT_SERVING
  v1::Session session;
  v1::SessionRequest get;
  get.set_session_id(id);
  const grpc::Status refused = Call(*stub_, &v1::Tuner::Stub::GetSession, get, &session);
  EXPECT_EQ(refused.error_code(), grpc::StatusCode::UNAVAILABLE);
  EXPECT_THAT(refused.error_message(), ::testing::HasSubstr("shutting down"));
  manager_.Shutdown();  // finishes the queues, as the real manager does
  v1::SessionEvent event;
  while (reader->Read(&event)) {
  }
  const grpc::Status ended = reader->Finish();
  EXPECT_EQ(ended.error_code(), grpc::StatusCode::UNAVAILABLE);
  EXPECT_THAT(ended.error_message(), ::testing::HasSubstr("shutting down"));
  server_->Shutdown(std::chrono::system_clock::now() + std::chrono::seconds(30));
  EXPECT_EQ(server_->service().open_watch_streams(), 0);
  EXPECT_FALSE(std::filesystem::exists(dir_.path() / "sltuned.sock"));  // gRPC removes its socket
}

TEST_F(WatchStreamTest, ServerShutdownWithAnOpenStreamCancelsIt) {
  const std::string id = CreateFakeSession();
  grpc::ClientContext context;
  v1::WatchSessionRequest request;
  request.set_session_id(id);
  auto reader = stub_->WatchSession(&context, request);
  auto queue = manager_.WatchQueue(0);
  ASSERT_NE(queue, nullptr);
  // The queue never finishes: only the deadline ends the stream.
  server_->Shutdown(std::chrono::system_clock::now());
  EXPECT_EQ(server_->service().open_watch_streams(), 0);
  EXPECT_TRUE(queue->cancelled());
  v1::SessionEvent event;
  while (reader->Read(&event)) {
  }
  EXPECT_FALSE(reader->Finish().ok());
}

}  // namespace
}  // namespace sltune::server
