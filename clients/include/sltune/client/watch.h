// Following a session's progress stream (WatchSession): the live terminal view
// (progress bar, braille loss plot, held-out metrics, redrawn in place), plain
// lines when stdout is not a terminal, or one JSON event per line. Used by
// `sltune watch`, `sltune start --wait` and `sltune demo`.
#pragma once

#include <cstdio>
#include <optional>
#include <string>
#include <vector>

#include "sltune/client/connection.h"
#include "sltune/client/figures.h"
#include "sltune/client/terminal.h"
#include "sltune/v1/tuner.pb.h"

namespace sltune::client {

// Everything the live view shows; RenderWatchFrame is a pure function of it.
struct WatchFrame {
  std::string session_id;
  std::string name;
  std::string rig;
  v1::SessionState state = v1::SESSION_STATE_UNSPECIFIED;
  ProgressLine progress;
  Curve loss;                 // (iteration, training loss)
  bool has_metrics = false;
  int metrics_iteration = 0;
  v1::Metrics metrics;
  std::string note;           // the latest checkpoint or warning
};

// The frame's lines for a terminal `columns` wide, the plot `plot_rows` high;
// none is wider than `columns` (FitToColumns: a wrapped line would break the
// redraw in place and leave a stale copy of the title above the view).
std::vector<std::string> RenderWatchFrame(const WatchFrame& frame, int columns, int plot_rows);

// "RUNNING" for SESSION_STATE_RUNNING.
std::string StateName(v1::SessionState state);
bool IsEnded(v1::SessionState state);  // FINISHED, STOPPED, FAILED

// Adds (iteration, value) to a curve, dropping later points first: after a
// resume the daemon repeats the iterations since the checkpoint, and the
// repeated ones replace the lost ones.
void AddPoint(Curve& curve, int iteration, double value);

enum class WatchStyle {
  kLive,   // redraw in place (a terminal)
  kLines,  // one line per event
  kJson,   // one SessionEvent per line (the proto JSON mapping)
  kQuiet,  // nothing (history for `plot`)
};

struct WatchOptions {
  int from_iteration = -1;     // history from this iteration; -1 = live events only
  WatchStyle style = WatchStyle::kLines;
  bool stop_at_live = false;   // return at the first live event (history only), or after 2 s idle
  int line_every = 1;          // kLines: print every n-th iteration (other events always)
  // Live iteration events per second at most (WatchSessionRequest.max_iteration_rate_hz):
  // unset = the daemon's default (10 Hz), 0 = every iteration.
  std::optional<double> max_iteration_rate_hz;
};

struct WatchResult {
  v1::Session session;         // as the daemon reports it after the stream ended
  Curve loss;
  Curve heldout_exact;         // (iteration, exact fraction) of each metrics event
};

// What one event of the stream does to the view: updates `frame` and the
// curves of `result`, and says what kLines prints for it ("" = nothing, e.g.
// an iteration between two `line_every`) and whether the live view redraws at
// once. The ETA shown is the daemon's (IterationEvent.eta_s, core/eta.h), for
// history and live events alike; 0 once the session ended.
struct WatchEventEffect {
  std::string line;
  bool important = false;
};
WatchEventEffect ApplyWatchEvent(const v1::SessionEvent& event, int line_every, WatchFrame& frame,
                                 WatchResult& result);

// How `watch` and `start --wait` follow a session: JSON with --json, else the
// live view on a terminal, else lines.
WatchStyle FollowStyle(bool json, bool terminal);

// Whether `sltune start` prints its "session ID on RIG: STATE" line: not with
// --json, and not when --wait goes on to the live view, whose title is the
// only title (the line would show the same id, rig and state twice).
bool StartPrintsSessionLine(bool json, bool wait, bool terminal);

// Streams until the session ends (or, with stop_at_live, the history is read).
// Throws CommandError when the stream fails (e.g. kUnreachable when the daemon
// goes away).
WatchResult WatchSession(Connection& connection, const std::string& session_id, const WatchOptions& options,
                         std::FILE* out);

// True when stdout is a terminal; its width in columns (80 when unknown).
bool StdoutIsTerminal();
int TerminalColumns();

}  // namespace sltune::client
