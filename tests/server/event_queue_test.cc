// The per-watcher queue: bounded, coalescing iteration events exactly as
// session_manager.h / event_queue.h describe, never dropping other events;
// and the fan-out that feeds those queues from a session.
#include "event_queue.h"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <functional>
#include <future>
#include <thread>
#include <vector>

namespace sltune::server {
namespace {

v1::SessionEvent Iteration(int i, bool live = true) {
  v1::SessionEvent e;
  e.set_sequence(i + 1);
  e.set_live(live);
  e.mutable_iteration()->set_iteration(i);
  return e;
}

v1::SessionEvent Metrics(int i) {
  v1::SessionEvent e;
  e.set_live(true);
  e.mutable_metrics()->set_iteration(i);
  return e;
}

v1::SessionEvent State(v1::SessionState state) {
  v1::SessionEvent e;
  e.set_live(true);
  e.mutable_state()->set_state(state);
  return e;
}

std::vector<v1::SessionEvent> Drain(WatcherQueue& q) {
  std::vector<v1::SessionEvent> out;
  v1::SessionEvent e;
  while (q.TryPop(&e)) out.push_back(e);
  return out;
}

TEST(WatcherQueue, BelowTheBoundEveryEventIsQueuedInOrder) {
  WatcherQueue q(4);
  for (int i = 0; i < 4; ++i) q.Push(Iteration(i));
  const auto events = Drain(q);
  ASSERT_EQ(events.size(), 4u);
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(events[i].iteration().iteration(), i);
    EXPECT_EQ(events[i].coalesced(), 0);
  }
}

TEST(WatcherQueue, WhenFullAnIterationReplacesTheNewestQueuedIteration) {
  WatcherQueue q(3);
  for (int i = 0; i < 3; ++i) q.Push(Iteration(i));
  q.Push(Iteration(3));  // replaces 2
  EXPECT_EQ(q.size(), 3u);
  q.Push(Iteration(4));  // replaces 3 (which stood for 2 as well)
  EXPECT_EQ(q.size(), 3u);
  const auto events = Drain(q);
  ASSERT_EQ(events.size(), 3u);
  EXPECT_EQ(events[0].iteration().iteration(), 0);
  EXPECT_EQ(events[0].coalesced(), 0);
  EXPECT_EQ(events[1].iteration().iteration(), 1);
  EXPECT_EQ(events[1].coalesced(), 0);
  EXPECT_EQ(events[2].iteration().iteration(), 4);
  EXPECT_EQ(events[2].coalesced(), 2) << "iterations 2 and 3 were dropped before 4";
  // Drained: room again, no coalescing.
  q.Push(Iteration(5));
  const auto more = Drain(q);
  ASSERT_EQ(more.size(), 1u);
  EXPECT_EQ(more[0].coalesced(), 0);
}

TEST(WatcherQueue, StateAndMetricsEventsAreNeverDroppedAndOrderIsKept) {
  WatcherQueue q(2);
  q.Push(Iteration(0));
  q.Push(Iteration(1));
  q.Push(Metrics(1));                       // beyond the bound, still queued
  q.Push(State(v1::SESSION_STATE_PAUSED));  // likewise
  EXPECT_EQ(q.size(), 4u);
  q.Push(Iteration(2));  // replaces iteration 1, appended after the state event
  const auto events = Drain(q);
  ASSERT_EQ(events.size(), 4u);
  EXPECT_EQ(events[0].iteration().iteration(), 0);
  EXPECT_TRUE(events[1].has_metrics());
  EXPECT_TRUE(events[2].has_state());
  EXPECT_EQ(events[3].iteration().iteration(), 2);
  EXPECT_EQ(events[3].coalesced(), 1);
}

TEST(WatcherQueue, AQueueFullOfOtherEventsTakesOneIterationBeyondTheBound) {
  WatcherQueue q(2);
  q.Push(Metrics(0));
  q.Push(Metrics(1));
  q.Push(Iteration(2));  // full of metrics: queued beyond the bound
  EXPECT_EQ(q.size(), 3u);
  q.Push(Iteration(3));  // coalesces into 2
  q.Push(Iteration(4));  // and again
  EXPECT_EQ(q.size(), 3u);
  const auto events = Drain(q);
  ASSERT_EQ(events.size(), 3u);
  EXPECT_TRUE(events[0].has_metrics());
  EXPECT_TRUE(events[1].has_metrics());
  EXPECT_EQ(events[2].iteration().iteration(), 4);
  EXPECT_EQ(events[2].coalesced(), 2);
}

TEST(WatcherQueue, HistoryDoesNotCountAgainstTheBound) {
  WatcherQueue q(2);
  for (int i = 0; i < 10; ++i) q.Push(Iteration(i, /*live=*/false));
  q.Push(Iteration(10));
  q.Push(Iteration(11));
  q.Push(Iteration(12));  // replaces 11, never a history event
  const auto events = Drain(q);
  ASSERT_EQ(events.size(), 12u);
  for (int i = 0; i < 10; ++i) {
    EXPECT_FALSE(events[i].live());
    EXPECT_EQ(events[i].iteration().iteration(), i);
  }
  EXPECT_EQ(events[10].iteration().iteration(), 10);
  EXPECT_EQ(events[11].iteration().iteration(), 12);
  EXPECT_EQ(events[11].coalesced(), 1);
}

TEST(WatcherQueue, DoneAfterFinishOnceDrainedAndNotifiedForEachQueuedEvent) {
  WatcherQueue q(4);
  int notified = 0;
  q.SetNotify([&] { ++notified; });
  q.Push(Iteration(0));
  q.Push(State(v1::SESSION_STATE_FINISHED));
  EXPECT_EQ(notified, 2);
  EXPECT_FALSE(q.Done());
  q.Finish();
  EXPECT_EQ(notified, 3);
  EXPECT_FALSE(q.Done()) << "events are still queued";
  Drain(q);
  EXPECT_TRUE(q.Done());
  q.Push(Iteration(1));  // after Finish: ignored
  EXPECT_EQ(q.size(), 0u);
}

TEST(WatcherQueue, CancelDropsEverythingAndStopsNotifying) {
  WatcherQueue q(4);
  int notified = 0;
  q.SetNotify([&] { ++notified; });
  q.Push(Iteration(0));
  q.Cancel();
  EXPECT_TRUE(q.cancelled());
  EXPECT_TRUE(q.Done());
  EXPECT_EQ(q.size(), 0u);
  q.Push(Iteration(1));
  EXPECT_EQ(notified, 1);
  v1::SessionEvent e;
  EXPECT_FALSE(q.TryPop(&e));
}

// ---- EventFanout: the session's side ----------------------------------------

std::vector<int> IterationsOf(const std::vector<v1::SessionEvent>& events) {
  std::vector<int> out;
  for (const auto& e : events)
    if (e.has_iteration()) out.push_back(e.iteration().iteration());
  return out;
}

// Blocks the dispatcher's thread (inside a notify it runs) until released, so
// that a test can tell deliveries by the fan-out thread from pulls by TryPop.
class BlockedDispatcher {
 public:
  BlockedDispatcher()
      : blocker_(std::make_shared<EventFanout>(&dispatcher_)),
        queue_(std::make_shared<WatcherQueue>(4)) {
    blocker_->Add(queue_);
    auto released = release_.get_future().share();
    queue_->SetNotify([this, released] {
      entered_.set_value();
      released.wait();
    });
    blocker_->Publish(Iteration(0), false);
    entered_.get_future().wait();  // the fan-out thread is stuck in that notify now
  }
  ~BlockedDispatcher() { Release(); }
  void Release() {
    if (!released_) release_.set_value();
    released_ = true;
  }
  FanoutDispatcher* get() { return &dispatcher_; }

 private:
  FanoutDispatcher dispatcher_;
  std::promise<void> entered_, release_;
  bool released_ = false;
  std::shared_ptr<EventFanout> blocker_;
  std::shared_ptr<WatcherQueue> queue_;
};

TEST(EventFanout, WhatWasPublishedIsPoppedEvenBeforeTheFanoutThreadRuns) {
  BlockedDispatcher blocked;
  auto fanout = std::make_shared<EventFanout>(blocked.get());
  auto queue = std::make_shared<WatcherQueue>(64);
  fanout->Add(queue);
  for (int i = 0; i < 5; ++i) fanout->Publish(Iteration(i), false);
  EXPECT_EQ(queue->size(), 0u) << "the fan-out thread is blocked: nothing was pushed yet";
  EXPECT_EQ(IterationsOf(Drain(*queue)), (std::vector<int>{0, 1, 2, 3, 4}))
      << "TryPop pulls them, in order";
}

TEST(EventFanout, TheFanoutThreadDeliversABatchWithOneNotificationPerQueue) {
  std::vector<std::shared_ptr<WatcherQueue>> queues;
  std::atomic<int> notified{0};
  std::shared_ptr<EventFanout> fanout;
  {
    BlockedDispatcher blocked;
    fanout = std::make_shared<EventFanout>(blocked.get());
    for (int w = 0; w < 3; ++w) {
      queues.push_back(std::make_shared<WatcherQueue>(64));
      queues.back()->SetNotify([&] { ++notified; });
      fanout->Add(queues.back());
    }
    for (int i = 0; i < 5; ++i) fanout->Publish(Iteration(i), false);
    EXPECT_EQ(notified.load(), 0);
    blocked.Release();
    // A liveness bound only: the fan-out thread delivers as soon as it is free.
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
    while (notified.load() < 3 && std::chrono::steady_clock::now() < deadline)
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }  // joins the fan-out thread: every notification it would make is made
  EXPECT_EQ(notified.load(), 3) << "five events, one notification for each of the three queues";
  std::vector<const SharedEvent*> first;
  for (const auto& queue : queues) {
    EXPECT_EQ(queue->size(), 5u) << "delivered by the fan-out thread, not pulled";
    std::vector<WatcherEvent> popped;
    WatcherEvent e;
    while (queue->TryPop(&e)) popped.push_back(e);
    ASSERT_EQ(popped.size(), 5u);
    for (int i = 0; i < 5; ++i) {
      if (first.size() < 5) first.push_back(popped[i].shared.get());
      EXPECT_EQ(popped[i].shared.get(), first[i]) << "the same event object in every queue";
      EXPECT_TRUE(popped[i].wire_is_exact());
      EXPECT_EQ(popped[i].shared->wire, popped[i].shared->event.SerializeAsString());
    }
  }
}

TEST(EventFanout, EveryWatcherSharesOneSerializedEvent) {
  auto fanout = std::make_shared<EventFanout>(nullptr);  // delivers on Publish's thread
  auto a = std::make_shared<WatcherQueue>(8), b = std::make_shared<WatcherQueue>(8);
  fanout->Add(a);
  fanout->Add(b);
  fanout->Publish(Iteration(7), false);
  WatcherEvent from_a, from_b;
  ASSERT_TRUE(a->TryPop(&from_a));
  ASSERT_TRUE(b->TryPop(&from_b));
  EXPECT_EQ(from_a.shared.get(), from_b.shared.get()) << "one event, not a copy per watcher";
  EXPECT_TRUE(from_a.wire_is_exact());
  v1::SessionEvent parsed;
  ASSERT_TRUE(parsed.ParseFromString(from_a.shared->wire));
  EXPECT_EQ(parsed.iteration().iteration(), 7);
  EXPECT_TRUE(parsed.live());
}

TEST(EventFanout, ACoalescedEventIsNotSentAsTheSharedBytes) {
  auto fanout = std::make_shared<EventFanout>(nullptr);
  auto queue = std::make_shared<WatcherQueue>(1);
  fanout->Add(queue);
  fanout->Publish(Iteration(0), false);
  fanout->Publish(Iteration(1), false);  // replaces 0
  WatcherEvent e;
  ASSERT_TRUE(queue->TryPop(&e));
  EXPECT_EQ(e.coalesced, 1);
  EXPECT_FALSE(e.wire_is_exact()) << "the shared bytes say coalesced = 0";
  v1::SessionEvent copy;
  e.CopyTo(&copy);
  EXPECT_EQ(copy.iteration().iteration(), 1);
  EXPECT_EQ(copy.coalesced(), 1);
}

TEST(EventFanout, AnEndingEventFinishesItsWatchersAndAddedOnesSeeOnlyLaterEvents) {
  auto fanout = std::make_shared<EventFanout>(nullptr);
  auto early = std::make_shared<WatcherQueue>(8);
  fanout->Add(early);
  fanout->Publish(Iteration(0), false);
  auto late = std::make_shared<WatcherQueue>(8);
  fanout->Add(late);  // iteration 0 is history for it: not live
  fanout->Publish(State(v1::SESSION_STATE_FINISHED), true);
  fanout->Publish(Iteration(1), false);  // nobody is watching any more
  const auto early_events = Drain(*early);
  ASSERT_EQ(early_events.size(), 2u);
  EXPECT_EQ(early_events[0].iteration().iteration(), 0);
  EXPECT_TRUE(early_events[1].has_state());
  EXPECT_TRUE(early->Done());
  const auto late_events = Drain(*late);
  ASSERT_EQ(late_events.size(), 1u);
  EXPECT_TRUE(late_events[0].has_state());
  EXPECT_TRUE(late->Done());
}

TEST(EventFanout, FinishAllAndCancelledWatchers) {
  BlockedDispatcher blocked;
  auto fanout = std::make_shared<EventFanout>(blocked.get());
  auto kept = std::make_shared<WatcherQueue>(8), gone = std::make_shared<WatcherQueue>(8);
  fanout->Add(kept);
  fanout->Add(gone);
  gone->Cancel();
  fanout->Publish(Iteration(0), false);
  fanout->FinishAll();  // hands out iteration 0 first, synchronously
  EXPECT_EQ(kept->size(), 1u);
  EXPECT_EQ(gone->size(), 0u);
  Drain(*kept);
  EXPECT_TRUE(kept->Done());
  EXPECT_TRUE(gone->Done());
}

// ---- the per-watcher rate (WatchSessionRequest.max_iteration_rate_hz) ----------

// A clock the test moves by hand.
struct ManualClock {
  WatcherQueue::Clock::time_point now{};
  void Advance(int ms) { now += std::chrono::milliseconds(ms); }
  std::function<WatcherQueue::Clock::time_point()> fn() {
    return [this] { return now; };
  }
};

// Every iteration published is represented exactly once: sent, or counted in
// the `coalesced` of a later one sent.
std::int64_t Represented(const std::vector<v1::SessionEvent>& events) {
  std::int64_t total = 0;
  for (const auto& e : events)
    if (e.has_iteration()) total += 1 + e.coalesced();
  return total;
}

TEST(WatcherQueueRate, AtMostOneIterationPerIntervalTheRestCoalesceIntoTheNextOneSent) {
  ManualClock clock;
  WatcherQueue q(256, std::chrono::milliseconds(100), clock.fn());
  v1::SessionEvent e;
  q.Push(Iteration(0));  // the first one goes at once
  ASSERT_TRUE(q.TryPop(&e));
  EXPECT_EQ(e.iteration().iteration(), 0);
  clock.Advance(10);
  q.Push(Iteration(1));  // too soon, and nothing queued to replace: held
  EXPECT_TRUE(q.holding());
  EXPECT_EQ(q.size(), 0u);
  clock.Advance(10);
  q.Push(Iteration(2));  // replaces the held one
  EXPECT_FALSE(q.TryPop(&e)) << "20 ms after the last one: still held";
  clock.Advance(79);
  EXPECT_FALSE(q.TryPop(&e)) << "99 ms: still held";
  clock.Advance(1);
  ASSERT_TRUE(q.TryPop(&e)) << "100 ms after the last one sent";
  EXPECT_EQ(e.iteration().iteration(), 2);
  EXPECT_EQ(e.coalesced(), 1) << "iteration 1 was skipped";
  EXPECT_FALSE(q.holding());
  // 100 ms later the next one goes at once again.
  clock.Advance(100);
  q.Push(Iteration(3));
  ASSERT_TRUE(q.TryPop(&e));
  EXPECT_EQ(e.iteration().iteration(), 3);
  EXPECT_EQ(e.coalesced(), 0);
}

TEST(WatcherQueueRate, ASoonerIterationReplacesTheOneStillQueued) {
  ManualClock clock;
  WatcherQueue q(256, std::chrono::milliseconds(100), clock.fn());
  q.Push(Iteration(0));
  for (int i = 1; i < 5; ++i) {
    clock.Advance(5);
    q.Push(Iteration(i));
  }
  EXPECT_FALSE(q.holding()) << "iteration 0 was not written yet, so each newer one took its place";
  const auto events = Drain(q);
  ASSERT_EQ(events.size(), 1u);
  EXPECT_EQ(events[0].iteration().iteration(), 4);
  EXPECT_EQ(events[0].coalesced(), 4);
}

TEST(WatcherQueueRate, OtherEventsAreNeverDelayedAndAHeldIterationGoesJustBeforeThem) {
  ManualClock clock;
  WatcherQueue q(256, std::chrono::milliseconds(100), clock.fn());
  v1::SessionEvent e;
  q.Push(Iteration(0));
  ASSERT_TRUE(q.TryPop(&e));
  clock.Advance(1);
  q.Push(Iteration(1));
  q.Push(Iteration(2));
  ASSERT_TRUE(q.holding());
  q.Push(Metrics(2));  // at once, with the held iteration ahead of it
  q.Push(State(v1::SESSION_STATE_PAUSED));
  const auto events = Drain(q);
  ASSERT_EQ(events.size(), 3u);
  EXPECT_EQ(events[0].iteration().iteration(), 2);
  EXPECT_EQ(events[0].coalesced(), 1);
  EXPECT_TRUE(events[1].has_metrics());
  EXPECT_TRUE(events[2].has_state());
  // The flushed iteration counts as sent: the next one waits its interval.
  clock.Advance(50);
  q.Push(Iteration(3));
  EXPECT_TRUE(q.holding());
}

TEST(WatcherQueueRate, FinishSendsTheHeldIterationAndHistoryIsNeverThinned) {
  ManualClock clock;
  WatcherQueue q(256, std::chrono::milliseconds(100), clock.fn());
  for (int i = 0; i < 50; ++i) q.Push(Iteration(i, /*live=*/false));
  q.Push(Iteration(50));
  for (int i = 51; i < 60; ++i) q.Push(Iteration(i));  // no time passes
  q.Finish();
  EXPECT_FALSE(q.holding());
  const auto events = Drain(q);
  EXPECT_TRUE(q.Done());
  ASSERT_EQ(events.size(), 51u) << "all 50 history events, then one live one";
  for (int i = 0; i < 50; ++i) EXPECT_EQ(events[i].iteration().iteration(), i);
  EXPECT_EQ(events[50].iteration().iteration(), 59);
  EXPECT_EQ(Represented(events), 60);
}

TEST(WatcherQueueRate, AThousandIterationsInTenSecondsReachAWatcherAsAHundredAndOne) {
  // 100 it/s for 10 s, at 10 Hz, read as fast as it comes: one event per
  // 100 ms interval (plus the very first), every iteration represented once.
  ManualClock clock;
  WatcherQueue q(256, std::chrono::milliseconds(100), clock.fn());
  std::vector<v1::SessionEvent> events;
  v1::SessionEvent e;
  for (int i = 0; i <= 1000; ++i) {
    q.Push(Iteration(i));
    while (q.TryPop(&e)) events.push_back(e);
    clock.Advance(10);
  }
  q.Finish();
  while (q.TryPop(&e)) events.push_back(e);
  EXPECT_EQ(events.size(), 101u);
  EXPECT_EQ(Represented(events), 1001);
  EXPECT_EQ(events.back().iteration().iteration(), 1000);
  for (std::size_t k = 1; k < events.size(); ++k)
    EXPECT_GT(events[k].iteration().iteration(), events[k - 1].iteration().iteration());
}

TEST(WatcherQueueRate, ZeroIntervalQueuesEveryIteration) {
  ManualClock clock;
  WatcherQueue q(256, WatcherQueue::Clock::duration::zero(), clock.fn());
  for (int i = 0; i < 100; ++i) q.Push(Iteration(i));
  EXPECT_EQ(Drain(q).size(), 100u);
}

TEST(EventFanoutRate, TheFanoutThreadSendsAHeldIterationWhenItsIntervalIsOver) {
  // The real clock and dispatcher: nobody pops or publishes after the burst,
  // so only the dispatcher's timer can queue the newest iteration.
  FanoutDispatcher dispatcher;
  auto fanout = std::make_shared<EventFanout>(&dispatcher);
  auto queue = std::make_shared<WatcherQueue>(256, std::chrono::milliseconds(20));
  std::atomic<int> notified{0};
  queue->SetNotify([&] { ++notified; });
  fanout->Add(queue);
  fanout->Publish(Iteration(0), false);
  // A liveness bound only: the fan-out thread delivers when it gets the CPU.
  const auto wait_for = [](const std::function<bool()>& condition) {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
    while (!condition() && std::chrono::steady_clock::now() < deadline)
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    return condition();
  };
  ASSERT_TRUE(wait_for([&] { return queue->size() == 1u; }));
  v1::SessionEvent e;
  ASSERT_TRUE(queue->TryPop(&e));
  for (int i = 1; i < 10; ++i) fanout->Publish(Iteration(i), false);
  // The burst takes far less than 20 ms, so some are held or coalesced; in
  // the end the newest is queued by the timer without anyone asking.
  ASSERT_TRUE(wait_for([&] { return queue->size() >= 1u && !queue->holding(); }));
  std::vector<v1::SessionEvent> events{e};
  WatcherEvent popped;
  while (queue->TryPop(&popped)) {
    v1::SessionEvent copy;
    popped.CopyTo(&copy);
    events.push_back(copy);
  }
  EXPECT_EQ(events.back().iteration().iteration(), 9);
  EXPECT_EQ(Represented(events), 10);
  EXPECT_GE(notified.load(), 2);
  dispatcher.Stop();
}

}  // namespace
}  // namespace sltune::server
