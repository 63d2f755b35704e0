// The watch view's text: progress bar, braille loss plot, durations, tables,
// as exact strings.
#include "sltune/client/terminal.h"

#include <gtest/gtest.h>

#include "sltune/client/watch.h"

namespace sltune::client {
namespace {

TEST(TerminalSafeTest, EscapesWhatATerminalWouldActOn) {
  // ESC (a colour, a title), BEL, CR, backspace, DEL and the C1 CSI are shown, not obeyed.
  EXPECT_EQ(TerminalSafe("\x1b[31mred\x1b]0;title\x07"), "\\x1b[31mred\\x1b]0;title\\x07");
  EXPECT_EQ(TerminalSafe(std::string("a\0b", 3)), "a\\x00b");
  EXPECT_EQ(TerminalSafe("over\rwrite\b\x7f"), "over\\x0dwrite\\x08\\x7f");
  EXPECT_EQ(TerminalSafe("\xc2\x9b"
                         "2J"),
            "\\u009b2J");
  // Text, tabs, newlines and other UTF-8 pass untouched.
  EXPECT_EQ(TerminalSafe("caf\xc3\xa9\tK = 4\n"), "caf\xc3\xa9\tK = 4\n");
  EXPECT_EQ(TerminalSafe("\xc2\xa0nbsp"), "\xc2\xa0nbsp");
}

TEST(TerminalSafeTest, TablesPrintCellsSafely) {
  const std::string table = RenderTable({{"id", "name"}, {"s-1", "\x1b[2Jevil"}});
  EXPECT_EQ(table.find('\x1b'), std::string::npos) << table;
  EXPECT_NE(table.find("\\x1b[2Jevil"), std::string::npos) << table;
}

TEST(DurationTest, Formats) {
  EXPECT_EQ(FormatDuration(0), "--");
  EXPECT_EQ(FormatDuration(-3), "--");
  EXPECT_EQ(FormatDuration(42), "42s");
  EXPECT_EQ(FormatDuration(59.6), "1m00s");
  EXPECT_EQ(FormatDuration(65), "1m05s");
  EXPECT_EQ(FormatDuration(3720), "1h02m");
  EXPECT_EQ(FormatDuration(90000), "1d01h");
}

TEST(BarTest, EighthsOfACell) {
  EXPECT_EQ(RenderBar(0.0, 2), "  ");
  EXPECT_EQ(RenderBar(0.5, 4), "██  ");
  EXPECT_EQ(RenderBar(0.3, 2), "▋ ");     // 4.8 eighths -> 5: U+258B
  EXPECT_EQ(RenderBar(0.5, 1), "▌");      // half a cell: U+258C
  EXPECT_EQ(RenderBar(1.0 / 8, 1), "▏");  // one eighth: U+258F
  EXPECT_EQ(RenderBar(1.0, 3), "███");
  EXPECT_EQ(RenderBar(7.0, 2), "██");  // clamped
  EXPECT_EQ(DisplayWidth(RenderBar(0.37, 20)), 20);
}

TEST(ProgressTest, IterationLossAndEta) {
  ProgressLine progress;
  progress.iteration = 120;
  progress.total = 300;
  progress.loss = 0.12341;
  progress.has_loss = true;
  progress.eta_s = 65;
  EXPECT_EQ(RenderProgress(progress, 10), "[████      ]  120/300   40.0%  loss 0.1234  ETA 1m05s");
  progress.has_loss = false;
  progress.eta_s = 0;
  progress.total = 0;
  EXPECT_EQ(RenderProgress(progress, 2), "[  ]  120  ETA --");
}

TEST(BrailleTest, RisingAndFallingLinesAreJoined) {
  // Two points in one cell: (left, bottom) then (right, top), joined up the right column.
  EXPECT_EQ(RenderBrailleChart({0.0, 1.0}, 1, 1), std::vector<std::string>{"⡸"});
  // (left, top) then (right, bottom).
  EXPECT_EQ(RenderBrailleChart({1.0, 0.0}, 1, 1), std::vector<std::string>{"⢱"});
}

TEST(BrailleTest, ConstantSitsMidHeightAndEmptyIsBlank) {
  EXPECT_EQ(RenderBrailleChart({5, 5, 5, 5}, 2, 1), std::vector<std::string>{"⠤⠤"});
  EXPECT_EQ(RenderBrailleChart({}, 2, 2), (std::vector<std::string>{"⠀⠀", "⠀⠀"}));
  // Fewer values than dot columns: interpolated across the whole width.
  EXPECT_EQ(RenderBrailleChart({5}, 2, 1), std::vector<std::string>{"⠤⠤"});
  // 0, 1 over 4 dot columns: 0, 1/3, 2/3, 1 -> rows 3, 2, 1, 0, one step each.
  EXPECT_EQ(RenderBrailleChart({0, 1}, 2, 1), std::vector<std::string>{"⡠⠊"});
}

TEST(BrailleTest, BucketsAreAveraged) {
  // 8 values on 2 dot columns: means 1 and 0 -> the same as {1, 0}.
  EXPECT_EQ(RenderBrailleChart({2, 0, 2, 0, 0, 0, 0, 0}, 1, 1), RenderBrailleChart({1, 0}, 1, 1));
}

TEST(LossPlotTest, FramedWithRangeAndIterations) {
  const std::vector<std::string> lines = RenderLossPlot({1.0, 0.0}, 0, 1, 1, 2);
  const std::vector<std::string> expected = {
      "         1 ┤⢱",
      "         0 ┤⢸",
      "           └ iterations 0 .. 1",
  };
  EXPECT_EQ(lines, expected);
}

TEST(LossPlotTest, EmptyPlotHasNoRange) {
  const std::vector<std::string> lines = RenderLossPlot({}, 0, 0, 2, 1);
  const std::vector<std::string> expected = {"           │⠀⠀", "           └ iterations"};
  EXPECT_EQ(lines, expected);
}

TEST(TableTest, ColumnsAlignOnCodePoints) {
  EXPECT_EQ(RenderTable({{"a", "bb"}, {"ccc", "d"}}), "a    bb\nccc  d\n");
  EXPECT_EQ(RenderTable({{"█", "x"}, {"ab", "y"}}), "█   x\nab  y\n");
}

TEST(WatchFrameTest, TitleProgressPlotMetrics) {
  WatchFrame frame;
  frame.session_id = "s-1";
  frame.name = "demo";
  frame.rig = "sim:board";
  frame.state = v1::SESSION_STATE_RUNNING;
  frame.progress = {150, 300, 0.5, true, 30};
  frame.loss = {{0, 1.0}, {149, 0.5}};
  frame.has_metrics = true;
  frame.metrics_iteration = 100;
  frame.metrics.set_exact(0.5);
  frame.metrics.set_within1(0.75);
  frame.metrics.set_mean_abs_error(2.125);
  frame.note = "checkpoint c-00000150 at iteration 150";
  const std::vector<std::string> lines = RenderWatchFrame(frame, 80, 4);
  ASSERT_EQ(lines.size(), 1u + 1u + 4u + 1u + 1u + 1u);
  EXPECT_EQ(lines[0], "s-1  demo  on sim:board  RUNNING");
  EXPECT_EQ(lines[1], "[" + RenderBar(0.5, 20) + "]  150/300   50.0%  loss 0.5000  ETA 30s");
  EXPECT_EQ(lines[2].rfind("         1 ┤", 0), 0u) << lines[2];
  EXPECT_EQ(lines[6], "           └ iterations 0 .. 149");
  // The long wording (85 code points) would wrap at 80 columns.
  EXPECT_EQ(lines[7], "held-out at iteration 100: 50.0% exact, 75.0% within 1, mean error 2.12");
  EXPECT_EQ(RenderWatchFrame(frame, 90, 4)[7],
            "held-out rows at iteration 100: 50.0% exact, 75.0% within 1, mean error 2.12 columns");
  EXPECT_EQ(lines[8], "checkpoint c-00000150 at iteration 150");
  for (std::size_t r = 2; r < 6; ++r) EXPECT_EQ(DisplayWidth(lines[r]), 12 + 67) << r;
}

TEST(CurveTest, RepeatedIterationsReplaceLaterPoints) {
  Curve curve;
  for (int i = 0; i < 5; ++i) AddPoint(curve, i, i);
  AddPoint(curve, 3, 30.0);  // resumed from a checkpoint at 3
  ASSERT_EQ(curve.size(), 4u);
  EXPECT_EQ(curve.back(), (std::pair<int, double>{3, 30.0}));
}

TEST(StateNameTest, ShortNames) {
  EXPECT_EQ(StateName(v1::SESSION_STATE_RUNNING), "RUNNING");
  EXPECT_EQ(StateName(v1::SESSION_STATE_INTERRUPTED), "INTERRUPTED");
  EXPECT_TRUE(IsEnded(v1::SESSION_STATE_FAILED));
  EXPECT_FALSE(IsEnded(v1::SESSION_STATE_PAUSED));
}

}  // namespace
}  // namespace sltune::client
