#include "sltune/client/watch.h"

#include <sys/ioctl.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <mutex>
#include <thread>

#include "sltune/client/exit_codes.h"
#include "sltune/client/spec.h"
#include "printed.h"

namespace sltune::client {
namespace {

std::string Percent(double fraction) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.1f%%", 100.0 * fraction);
  return buffer;
}

std::string MetricsText(const v1::Metrics& m) {
  char buffer[160];
  std::snprintf(buffer, sizeof buffer, "%s exact, %s within 1, mean error %.2f columns", Percent(m.exact()).c_str(),
                Percent(m.within1()).c_str(), m.mean_abs_error());
  return buffer;
}

// Redraws a block of lines in place: the cursor goes back up over the
// previous frame and every line is cleared before it is written again.
class LiveView {
 public:
  explicit LiveView(std::FILE* out) : out_(out) {}
  void Draw(const std::vector<std::string>& lines) {
    if (drawn_ > 0) std::fprintf(out_, "\x1b[%dF", drawn_);
    for (const std::string& line : lines) std::fprintf(out_, "\x1b[2K%s\n", TerminalSafe(line).c_str());
    // A shorter frame leaves no stale lines below it.
    for (int extra = static_cast<int>(lines.size()); extra < drawn_; ++extra) std::fprintf(out_, "\x1b[2K\n");
    drawn_ = std::max(drawn_, static_cast<int>(lines.size()));
    std::fflush(out_);
  }

 private:
  std::FILE* out_;
  int drawn_ = 0;
};

}  // namespace

std::string StateName(v1::SessionState state) {
  std::string name = v1::SessionState_Name(state);
  const std::string prefix = "SESSION_STATE_";
  if (name.rfind(prefix, 0) == 0) name = name.substr(prefix.size());
  return name.empty() ? "UNKNOWN" : name;
}

bool IsEnded(v1::SessionState state) {
  return state == v1::SESSION_STATE_FINISHED || state == v1::SESSION_STATE_STOPPED ||
         state == v1::SESSION_STATE_FAILED;
}

void AddPoint(Curve& curve, int iteration, double value) {
  while (!curve.empty() && curve.back().first >= iteration) curve.pop_back();
  curve.emplace_back(iteration, value);
}

std::vector<std::string> RenderWatchFrame(const WatchFrame& frame, int columns, int plot_rows) {
  std::vector<std::string> lines;
  std::string title = frame.session_id;
  if (!frame.name.empty() && frame.name != frame.session_id) title += "  " + frame.name;
  title += "  on " + frame.rig + "  " + StateName(frame.state);
  lines.push_back(title);
  const int bar_width = std::clamp(columns - 60, 10, 40);
  lines.push_back(RenderProgress(frame.progress, bar_width));
  std::vector<double> losses;
  for (const auto& point : frame.loss) losses.push_back(point.second);
  const int plot_width = std::clamp(columns - 13, 10, 120);
  const int first = frame.loss.empty() ? 0 : frame.loss.front().first;
  const int last = frame.loss.empty() ? 0 : frame.loss.back().first;
  for (std::string& line : RenderLossPlot(losses, first, last, plot_width, plot_rows)) lines.push_back(std::move(line));
  if (frame.has_metrics) {
    const std::string at = std::to_string(frame.metrics_iteration);
    std::string metrics = "held-out rows at iteration " + at + ": " + MetricsText(frame.metrics);
    // 85 code points: a shorter wording keeps all the numbers on an 80-column terminal.
    if (DisplayWidth(metrics) > columns) {
      const v1::Metrics& m = frame.metrics;
      metrics = "held-out at iteration " + at + ": " +
                Printed("%s exact, %s within 1, mean error %.2f", Percent(m.exact()).c_str(),
                        Percent(m.within1()).c_str(), m.mean_abs_error());
    }
    lines.push_back(metrics);
  } else {
    lines.push_back("held-out rows: no metrics yet");
  }
  if (!frame.note.empty()) lines.push_back(frame.note);
  for (std::string& line : lines) line = FitToColumns(line, columns);
  return lines;
}

WatchStyle FollowStyle(bool json, bool terminal) {
  return json ? WatchStyle::kJson : terminal ? WatchStyle::kLive : WatchStyle::kLines;
}

bool StartPrintsSessionLine(bool json, bool wait, bool terminal) {
  return !json && !(wait && FollowStyle(json, terminal) == WatchStyle::kLive);
}

WatchEventEffect ApplyWatchEvent(const v1::SessionEvent& event, int line_every, WatchFrame& frame,
                                 WatchResult& result) {
  WatchEventEffect effect;
  switch (event.event_case()) {
    case v1::SessionEvent::kIteration: {
      const v1::IterationEvent& it = event.iteration();
      AddPoint(result.loss, it.iteration(), it.loss());
      frame.loss = result.loss;
      frame.progress.iteration = it.iteration() + 1;  // iterations done
      frame.progress.loss = it.loss();
      frame.progress.has_loss = true;
      frame.progress.eta_s = it.eta_s();  // the daemon's one estimate; 0 = unknown
      if (line_every <= 1 || (it.iteration() + 1) % line_every == 0 ||
          it.iteration() + 1 == frame.progress.total)
        effect.line = Printed("iteration %d/%d  loss %.4f  lr %.3g  captures %lld",
                              it.iteration() + 1, frame.progress.total, it.loss(),
                              it.learning_rate(), static_cast<long long>(it.captures()));
      break;
    }
    case v1::SessionEvent::kMetrics:
      AddPoint(result.heldout_exact, event.metrics().iteration(),
               event.metrics().heldout().exact());
      frame.has_metrics = true;
      frame.metrics_iteration = event.metrics().iteration();
      frame.metrics = event.metrics().heldout();
      effect.line = "held-out rows at iteration " + std::to_string(event.metrics().iteration()) +
                    ": " + MetricsText(event.metrics().heldout());
      effect.important = true;
      break;
    case v1::SessionEvent::kState:
      frame.state = event.state().state();
      if (IsEnded(frame.state)) frame.progress.eta_s = 0;
      effect.line = "state " + StateName(event.state().state());
      if (!event.state().reason().empty()) effect.line += " (" + event.state().reason() + ")";
      effect.important = true;
      break;
    case v1::SessionEvent::kCheckpoint:
      frame.note = "checkpoint " + event.checkpoint().checkpoint_id() + " at iteration " +
                   std::to_string(event.checkpoint().iteration());
      effect.line = frame.note;
      effect.important = true;
      break;
    case v1::SessionEvent::kWarning:
      frame.note = "warning: " + event.warning();
      effect.line = frame.note;
      effect.important = true;
      break;
    default:
      break;
  }
  return effect;
}

bool StdoutIsTerminal() { return ::isatty(STDOUT_FILENO) == 1; }

int TerminalColumns() {
  winsize size{};
  if (::ioctl(STDOUT_FILENO, TIOCGWINSZ, &size) == 0 && size.ws_col > 0) return size.ws_col;
  return 80;
}

WatchResult WatchSession(Connection& connection, const std::string& session_id, const WatchOptions& options,
                         std::FILE* out) {
  WatchResult result;
  {
    auto context = connection.NewContext(kUnaryTimeoutS);
    v1::SessionRequest request;
    request.set_session_id(session_id);
    connection.Check(connection.stub().GetSession(context.get(), request, &result.session), "GetSession " + session_id);
  }
  WatchFrame frame;
  frame.session_id = result.session.id();
  frame.name = result.session.name();
  frame.rig = result.session.rig();
  frame.state = result.session.state();
  frame.progress.iteration = result.session.iteration();
  frame.progress.total = result.session.total_iterations();
  frame.progress.eta_s = result.session.eta_s();
  if (result.session.iteration() > 0) {
    frame.progress.loss = result.session.last_loss();
    frame.progress.has_loss = true;
  }

  auto context = connection.NewContext(0);
  v1::WatchSessionRequest request;
  request.set_session_id(session_id);
  request.set_from_iteration(options.from_iteration);
  if (options.max_iteration_rate_hz) request.set_max_iteration_rate_hz(*options.max_iteration_rate_hz);
  std::unique_ptr<grpc::ClientReader<v1::SessionEvent>> reader = connection.stub().WatchSession(context.get(), request);

  // History only (plot): a session that is not running sends no live event,
  // so a watchdog cancels the stream after a quiet spell.
  std::mutex mutex;
  std::condition_variable wake;
  bool reading = true, cancelled_by_us = false;
  auto last_event = std::chrono::steady_clock::now();
  std::thread watchdog;
  if (options.stop_at_live) {
    watchdog = std::thread([&] {
      std::unique_lock<std::mutex> lock(mutex);
      while (reading) {
        if (std::chrono::steady_clock::now() - last_event > std::chrono::seconds(2)) {
          cancelled_by_us = true;
          context->TryCancel();
          return;
        }
        wake.wait_for(lock, std::chrono::milliseconds(200));
      }
    });
  }

  LiveView view(out);
  auto last_draw = std::chrono::steady_clock::time_point{};
  const int plot_rows = 8;
  auto draw = [&](bool force) {
    if (options.style != WatchStyle::kLive) return;
    const auto now = std::chrono::steady_clock::now();
    if (!force && now - last_draw < std::chrono::milliseconds(100)) return;
    last_draw = now;
    view.Draw(RenderWatchFrame(frame, TerminalColumns(), plot_rows));
  };
  draw(true);

  v1::SessionEvent event;
  while (reader->Read(&event)) {
    {
      std::lock_guard<std::mutex> lock(mutex);
      last_event = std::chrono::steady_clock::now();
    }
    if (options.stop_at_live && event.live()) {
      std::lock_guard<std::mutex> lock(mutex);
      cancelled_by_us = true;
      context->TryCancel();
      break;
    }
    if (options.style == WatchStyle::kJson) {
      std::fprintf(out, "%s\n", ToJson(event).c_str());
      std::fflush(out);
    }
    const WatchEventEffect effect = ApplyWatchEvent(event, options.line_every, frame, result);
    if (options.style == WatchStyle::kLines && !effect.line.empty()) {
      std::fprintf(out, "%s\n", TerminalSafe(effect.line).c_str());
      std::fflush(out);
    }
    draw(effect.important);
  }
  const grpc::Status status = reader->Finish();
  {
    std::lock_guard<std::mutex> lock(mutex);
    reading = false;
  }
  wake.notify_all();
  if (watchdog.joinable()) watchdog.join();
  if (!(cancelled_by_us && status.error_code() == grpc::StatusCode::CANCELLED))
    connection.Check(status, "WatchSession " + session_id);

  auto final_context = connection.NewContext(kUnaryTimeoutS);
  v1::SessionRequest get;
  get.set_session_id(session_id);
  connection.Check(connection.stub().GetSession(final_context.get(), get, &result.session), "GetSession " + session_id);
  frame.state = result.session.state();
  frame.progress.iteration = result.session.iteration();
  if (IsEnded(frame.state)) frame.progress.eta_s = 0;
  draw(true);
  return result;
}

}  // namespace sltune::client
