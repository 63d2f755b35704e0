// The watch view over a scripted event sequence: it shows the daemon's ETA
// (IterationEvent.eta_s), its lines fit the terminal whatever the note, and
// `start --wait` leaves the title to the live view (issue 17).
#include "sltune/client/watch.h"

#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "sltune/client/terminal.h"

namespace sltune::client {
namespace {

v1::SessionEvent IterationWithEta(int iteration, double eta_s, bool live) {
  v1::SessionEvent event;
  event.set_live(live);
  event.mutable_iteration()->set_iteration(iteration);
  event.mutable_iteration()->set_loss(0.5);
  event.mutable_iteration()->set_eta_s(eta_s);
  return event;
}

WatchFrame RunningFrame() {
  WatchFrame frame;
  frame.session_id = "s-20270101-120000-abcd";
  frame.name = "issue seventeen";
  frame.rig = "sim:board";
  frame.state = v1::SESSION_STATE_RUNNING;
  frame.progress.total = 1000;
  return frame;
}

TEST(WatchEventTest, TheViewShowsTheEventsEtaHistoryAndLiveAlike) {
  WatchFrame frame = RunningFrame();
  WatchResult result;
  // History (replayed) then live: each event's own estimate, none made up here.
  ApplyWatchEvent(IterationWithEta(268, 250.0, false), 1, frame, result);
  EXPECT_NE(RenderWatchFrame(frame, 110, 4)[1].find("269/1000"), std::string::npos);
  EXPECT_NE(RenderWatchFrame(frame, 110, 4)[1].find("ETA 4m10s"), std::string::npos);
  const WatchEventEffect effect =
      ApplyWatchEvent(IterationWithEta(269, 241.0, true), 1, frame, result);
  EXPECT_EQ(effect.line, "iteration 270/1000  loss 0.5000  lr 0  captures 0");
  EXPECT_FALSE(effect.important);
  const std::string progress = RenderWatchFrame(frame, 110, 4)[1];
  EXPECT_NE(progress.find("270/1000   27.0%"), std::string::npos) << progress;
  EXPECT_NE(progress.find("ETA 4m01s"), std::string::npos) << progress;
  ASSERT_EQ(result.loss.size(), 2u);

  // 0 from the daemon is "unknown" (e.g. a phase not timed yet after a restore).
  ApplyWatchEvent(IterationWithEta(270, 0.0, true), 1, frame, result);
  EXPECT_NE(RenderWatchFrame(frame, 110, 4)[1].find("ETA --"), std::string::npos);

  ApplyWatchEvent(IterationWithEta(271, 239.0, true), 1, frame, result);
  v1::SessionEvent ended;
  ended.mutable_state()->set_state(v1::SESSION_STATE_STOPPED);
  ended.mutable_state()->set_reason("stopped by a client");
  const WatchEventEffect stopped = ApplyWatchEvent(ended, 1, frame, result);
  EXPECT_EQ(stopped.line, "state STOPPED (stopped by a client)");
  EXPECT_TRUE(stopped.important);
  EXPECT_EQ(frame.progress.eta_s, 0);  // ended: nothing left
  EXPECT_NE(RenderWatchFrame(frame, 110, 4)[1].find("ETA --"), std::string::npos);
}

TEST(WatchEventTest, LinesEveryNthIterationAndTheLast) {
  WatchFrame frame = RunningFrame();
  frame.progress.total = 12;
  WatchResult result;
  std::vector<int> printed;
  for (int i = 0; i < 12; ++i)
    if (!ApplyWatchEvent(IterationWithEta(i, 1.0, true), 5, frame, result).line.empty())
      printed.push_back(i + 1);
  EXPECT_EQ(printed, (std::vector<int>{5, 10, 12}));
}

TEST(WatchFrameWidthTest, NoLineIsWiderThanTheTerminal) {
  WatchFrame frame = RunningFrame();
  for (int i = 0; i < 300; ++i) frame.loss.emplace_back(i, 1.0 / (1 + i));
  frame.progress = {270, 1000, 12345.678, true, 86400.0 * 3};
  frame.has_metrics = true;
  frame.metrics_iteration = 250;
  // A long warning, with what would move the cursor or wrap in it.
  std::string warning =
      "warning: checkpoint at iteration 250 failed: the disk is full\t(sessions/" +
      frame.session_id + "/checkpoints in the state directory;\n3 in a row; \x1b[2J ";
  for (int i = 0; i < 20; ++i) warning += "écriture impossible ⣿ ";
  frame.note = warning;
  for (int columns = 40; columns <= 200; ++columns) {
    const std::vector<std::string> lines = RenderWatchFrame(frame, columns, 8);
    ASSERT_EQ(lines.size(), 1u + 1u + 8u + 1u + 1u + 1u) << columns;
    for (std::size_t r = 0; r < lines.size(); ++r) {
      EXPECT_LE(DisplayWidth(lines[r]), columns)
          << "line " << r << " at " << columns << ": " << lines[r];
      EXPECT_EQ(lines[r].find_first_of("\t\n\x1b"), std::string::npos)
          << "line " << r << " at " << columns;
    }
  }
  // 110 columns (the tmux): the plot and the title are whole, the note cut.
  const std::vector<std::string> lines = RenderWatchFrame(frame, 110, 8);
  EXPECT_EQ(lines[0], "s-20270101-120000-abcd  issue seventeen  on sim:board  RUNNING");
  EXPECT_EQ(DisplayWidth(lines[2]), 12 + 97);  // label, tick and 97 braille cells
  EXPECT_EQ(DisplayWidth(lines.back()), 110);
  EXPECT_EQ(lines.back().substr(lines.back().size() - 3), "…");
}

TEST(FitToColumnsTest, CutsCodePointsNotBytes) {
  EXPECT_EQ(FitToColumns("short", 10), "short");
  EXPECT_EQ(FitToColumns("exactly10!", 10), "exactly10!");
  EXPECT_EQ(FitToColumns("eleven char", 10), "eleven ch…");
  EXPECT_EQ(FitToColumns("éééééé", 4), "ééé…");
  EXPECT_EQ(FitToColumns("⣿⣿⣿⣿", 4), "⣿⣿⣿⣿");
  EXPECT_EQ(FitToColumns("a\tb\nc", 10), "a b c");
  EXPECT_EQ(FitToColumns("\x1b[2J", 10), "\\x1b[2J");  // escaped first, then measured
  EXPECT_EQ(FitToColumns("abc", 1), "…");
  EXPECT_EQ(FitToColumns("abc", 0), "…");
}

TEST(StartLineTest, TheLiveViewsTitleIsTheOnlyTitle) {
  // start --wait on a terminal: the view draws "ID  on RIG  STATE" at once.
  EXPECT_FALSE(StartPrintsSessionLine(/*json=*/false, /*wait=*/true, /*terminal=*/true));
  EXPECT_EQ(FollowStyle(false, true), WatchStyle::kLive);
  // Lines (no title of their own) and a plain start keep it; --json never prints it.
  EXPECT_TRUE(StartPrintsSessionLine(false, true, false));
  EXPECT_EQ(FollowStyle(false, false), WatchStyle::kLines);
  EXPECT_TRUE(StartPrintsSessionLine(false, false, true));
  EXPECT_TRUE(StartPrintsSessionLine(false, false, false));
  EXPECT_FALSE(StartPrintsSessionLine(true, true, true));
  EXPECT_FALSE(StartPrintsSessionLine(true, false, false));
  EXPECT_EQ(FollowStyle(true, true), WatchStyle::kJson);
}

}  // namespace
}  // namespace sltune::client
