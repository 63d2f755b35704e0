// sltune sweep run: a slice of a sweep plan through the daemon's job queue.
// Each group of points is one session (created with wait_for_rig, so it
// queues in the daemon, which runs up to its max_running_virtual at once);
// the client keeps at most --parallel sessions in flight, watches each to the
// end (fetching the checkpoints its points need as they are written: the
// daemon keeps only the newest few), then evaluates every point of the group
// on the test rig with Evaluate and writes its result file. Slice 0 also
// evaluates the plan's reference codes (Evaluate with PatternSource.code,
// no session), before any session, each once: a rerun skips those written.
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <functional>
#include <map>
#include <mutex>
#include <optional>
#include <set>
#include <thread>
#include <vector>

#include "commands.h"
#include "private_daemon.h"
#include "sltune/client/exit_codes.h"
#include "sltune/client/formats.h"
#include "sltune/client/process.h"
#include "sltune/client/spec.h"
#include "sltune/client/terminal.h"
#include "sltune/client/watch.h"
#include "sltune/report/machine.h"
#include "sltune/sweep/run_facts.h"
#include "sweep.h"
#include "termination.h"

namespace sltune::client::sweep {
namespace {

using json = nlohmann::json;

// How much of the projector's range the patterns use (issue 18): the extremes,
// the 5th and 95th percentiles and the standard deviation of all K x N values.
// Half the contrast is half the signal against the same camera noise.
json PatternContrast(const v1::PatternSet& patterns) {
  std::vector<float> v(patterns.values().begin(), patterns.values().end());
  if (v.empty()) return json::object();
  double sum = 0, sum2 = 0;
  for (float x : v) sum += x, sum2 += static_cast<double>(x) * x;
  const double n = static_cast<double>(v.size()), mean = sum / n;
  std::sort(v.begin(), v.end());
  auto quantile = [&](double q) { return v[static_cast<std::size_t>(std::lround(q * (n - 1)))]; };
  return {{"min", v.front()},
          {"p05", quantile(0.05)},
          {"p95", quantile(0.95)},
          {"max", v.back()},
          {"std", std::sqrt(std::max(0.0, sum2 / n - mean * mean))}};
}

std::filesystem::path ReferencePath(const std::filesystem::path& out,
                                    const sltune::sweep::Reference& reference) {
  return out / sltune::sweep::kReferencesDir / (reference.id + ".json");
}

double Now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// The 1-minute load average (0 when unknown): how busy the machine was.
double LoadAverage() {
  try {
    const std::string text = ReadFile("/proc/loadavg");
    return std::stod(text);
  } catch (const std::exception&) {
    return 0;
  }
}

long long UnixMs() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

json MetricsJson(const v1::Metrics& m) {
  return {{"valid_pixels", m.valid_pixels()},
          {"decided_pixels", m.decided_pixels()},
          {"exact", m.exact()},
          {"within1", m.within1()},
          {"within2", m.within2()},
          {"mean_abs_error", m.mean_abs_error()},
          {"rms_error", m.rms_error()},
          {"undecided", m.undecided()}};
}

// Cumulative costs after each iteration, from the session's recorded history.
struct Cumulative {
  long long captures = 0;
  double capture_s = 0, jacobian_s = 0, ground_truth_s = 0, compute_s = 0;
};

class Runner {
 public:
  Runner(const Plan& plan, const RunOptions& options, const Slice& slice, Connection& connection)
      : plan_(plan), options_(options), slice_(slice), connection_(connection) {}

  // Returns the number of groups that failed.
  int Run(const std::vector<int>& groups) {
    groups_ = groups;
    std::vector<std::thread> workers;
    const int threads =
        std::max(1, std::min<int>(options_.parallel, static_cast<int>(groups.size())));
    for (int t = 0; t < threads; ++t) workers.emplace_back([this] { Work(); });
    for (auto& worker : workers) worker.join();
    return failures_;
  }

  // Evaluates the references not yet written (indices into Plan::references),
  // one after another; a failure is counted like a group's.
  void RunReferences(const std::vector<int>& references) {
    for (std::size_t n = 0; n < references.size(); ++n) {
      if (TerminationUnderway()) return;
      const sltune::sweep::Reference& reference =
          plan_.references[static_cast<std::size_t>(references[n])];
      const std::string tag = "[reference " + std::to_string(n + 1) + "/" +
                              std::to_string(references.size()) + "] " + reference.id;
      try {
        if (std::filesystem::exists(ReferencePath(options_.out, reference)))
          Say(tag + ": done before, skipped");
        else
          WriteReference(reference, tag);
      } catch (const CommandError& e) {
        Fail(tag, e.code(), e.what());
      } catch (const std::exception& e) {
        Fail(tag, ExitCode::kServerError, e.what());
      }
    }
  }

  const std::string& first_error() const { return first_error_; }
  ExitCode first_code() const { return first_code_; }

 private:
  void Say(const std::string& line) {
    std::lock_guard lock(print_mutex_);
    std::printf("%s\n", line.c_str());
    std::fflush(stdout);
  }

  void Work() {
    for (;;) {
      if (TerminationUnderway()) return;  // no new session on a daemon that is going away
      const std::size_t next = next_.fetch_add(1);
      if (next >= groups_.size()) return;
      const int group = groups_[next];
      const std::string tag = "[" + std::to_string(next + 1) + "/" +
                              std::to_string(groups_.size()) + "] " +
                              plan_
                                  .points[static_cast<std::size_t>(
                                      plan_.groups[static_cast<std::size_t>(group)].points[0])]
                                  .id;
      try {
        RunGroup(group, tag);
      } catch (const CommandError& e) {
        Fail(tag, e.code(), e.what());
      } catch (const std::exception& e) {
        Fail(tag, ExitCode::kServerError, e.what());
      }
    }
  }

  void Fail(const std::string& tag, ExitCode code, const std::string& what) {
    std::lock_guard lock(print_mutex_);
    if (TerminationUnderway()) {  // the failure is the signal's doing: say so once
      if (!told_termination_)
        std::fprintf(
            stderr,
            "sltune sweep: stopping on a signal: the sessions in flight are cut off; a rerun "
            "keeps the points done and trains the others again\n");
      told_termination_ = true;
    } else {
      std::fprintf(stderr, "sltune sweep: %s failed: %s\n", tag.c_str(), what.c_str());
    }
    if (failures_++ == 0) {
      first_error_ = tag + ": " + what;
      first_code_ = code;
    }
  }

  std::filesystem::path ResultPath(const sltune::sweep::Point& point) const {
    return options_.out / sltune::sweep::kPointsDir / (point.id + ".json");
  }

  v1::PatternSet GetPatterns(const std::string& id, const std::string& checkpoint) {
    return FetchPatterns(connection_, id, checkpoint);
  }

  v1::Session GetSession(const std::string& id) {
    auto context = connection_.NewContext(kUnaryTimeoutS);
    v1::SessionRequest request;
    request.set_session_id(id);
    v1::Session session;
    connection_.Check(connection_.stub().GetSession(context.get(), request, &session),
                      "GetSession " + id);
    return session;
  }

  // Reads a session's event stream from iteration 0 until it closes. For a
  // live session: until it ends, fetching the wanted checkpoints' patterns
  // and decoder as their events arrive. Returns per-iteration events.
  using Kept = std::map<int, std::pair<v1::PatternSet, v1::DecoderWeights>>;
  using OnCheckpoint = std::function<void(int, const std::map<int, v1::IterationEvent>&)>;
  std::map<int, v1::IterationEvent> Follow(const std::string& id, const std::vector<int>& wanted,
                                           Kept* kept, const OnCheckpoint& on_checkpoint = {}) {
    auto context = connection_.NewContext(0);
    v1::WatchSessionRequest request;
    request.set_session_id(id);
    request.set_from_iteration(0);
    request.set_max_queue(65536);
    request.set_max_iteration_rate_hz(0);  // every iteration: the sweep records the ones it wants
    auto reader = connection_.stub().WatchSession(context.get(), request);
    std::map<int, v1::IterationEvent> iterations;
    v1::SessionEvent event;
    while (reader->Read(&event)) {
      if (event.has_iteration()) {
        iterations[event.iteration().iteration()] = event.iteration();
      } else if (event.has_checkpoint() && kept) {
        const int at = event.checkpoint().iteration();
        if (std::binary_search(wanted.begin(), wanted.end(), at) && !kept->count(at)) {
          const std::string& checkpoint = event.checkpoint().checkpoint_id();
          (*kept)[at] = {GetPatterns(id, checkpoint), FetchDecoder(connection_, id, checkpoint)};
          if (on_checkpoint) on_checkpoint(at, iterations);
        }
      }
    }
    connection_.Check(reader->Finish(), "WatchSession " + id);
    return iterations;
  }

  v1::EvaluateResponse Evaluate(const v1::PatternSet& patterns, const v1::DecoderWeights& decoder,
                                int min_column, int max_column) {
    v1::EvaluateRequest request;
    request.set_rig(PrivateDaemon::AbsoluteRigSpec(plan_.test_rig));
    *request.mutable_patterns()->mutable_patterns() = patterns;
    *request.mutable_decoder()->mutable_weights() = decoder;
    request.mutable_options()->set_min_column(min_column);
    request.mutable_options()->set_max_column(max_column);
    return EvaluateRepeated(request);
  }

  // The request of one evaluation on the test rig, repeated --decode-repeats
  // times: the least decode time of the repeats is kept.
  v1::EvaluateResponse EvaluateRepeated(const v1::EvaluateRequest& request) {
    v1::EvaluateResponse best;
    for (int r = 0; r < std::max(1, options_.decode_repeats); ++r) {
      auto context = connection_.NewContext(0);
      v1::EvaluateResponse response;
      connection_.Check(connection_.stub().Evaluate(context.get(), request, &response),
                        "Evaluate on " + plan_.test_rig);
      if (r == 0 || response.decode_s() < best.decode_s()) best = response;
    }
    return best;
  }

  // A reference code scored as it is: its K captures per scan are its whole
  // cost (nothing is tuned), recorded as its captures.
  void WriteReference(const sltune::sweep::Reference& reference, const std::string& tag) {
    v1::EvaluateRequest request;
    request.set_rig(PrivateDaemon::AbsoluteRigSpec(plan_.test_rig));
    request.mutable_patterns()->set_code(reference.code);
    request.mutable_patterns()->set_num_patterns(reference.num_patterns);
    if (!reference.decoder.empty()) request.mutable_decoder()->set_spec(reference.decoder);
    const v1::EvaluateResponse result = EvaluateRepeated(request);
    const int k = result.patterns().num_patterns();
    const json out = {
        {"id", reference.id},
        {"code", reference.code},
        {"requested_num_patterns", reference.num_patterns},
        {"requested_decoder", reference.decoder},
        {"slice", slice_.ToString()},
        {"plan_hash", plan_.hash},
        {"test_rig", plan_.test_rig},
        {"num_patterns", k},
        {"decoder", result.decoder().kind()},
        {"metrics", MetricsJson(result.metrics())},
        {"truth", result.truth()},
        {"cost",
         {{"captures_per_scan", k},
          {"capture_rate_hz", plan_.capture_rate_hz},
          {"scan_rig_time_s", static_cast<double>(k) / plan_.capture_rate_hz},
          {"decode_s_per_frame", result.decode_s()},
          {"eval_capture_s", result.capture_s()},
          {"decode_repeats", std::max(1, options_.decode_repeats)}}},
        {"patterns_contrast", PatternContrast(result.patterns())},
        {"finished_unix_ms", UnixMs()},
    };
    WriteFile(ReferencePath(options_.out, reference), out.dump(2) + "\n");
    char line[256];
    std::snprintf(line, sizeof line,
                  "%s K = %d, decoder %s: %.1f%% no error, %.1f%% within 1, mean %.2f columns; "
                  "decode %.3f s/frame",
                  reference.code.c_str(), k, result.decoder().kind().c_str(),
                  100 * result.metrics().exact(), 100 * result.metrics().within1(),
                  result.metrics().mean_abs_error(), result.decode_s());
    Say(tag + ": " + line);
  }

  void RunGroup(int group_index, const std::string& tag) {
    const sltune::sweep::Group& group = plan_.groups[static_cast<std::size_t>(group_index)];
    std::vector<int> todo;
    for (int p : group.points)
      if (!std::filesystem::exists(ResultPath(plan_.points[static_cast<std::size_t>(p)])))
        todo.push_back(p);
    if (todo.empty()) {
      Say(tag + ": done before, skipped");
      return;
    }
    // Only the checkpoints that the remaining points need.
    std::vector<int> wanted;
    for (int p : todo)
      if (const int c = plan_.points[static_cast<std::size_t>(p)].checkpoint; c > 0)
        wanted.push_back(c);
    std::sort(wanted.begin(), wanted.end());
    wanted.erase(std::unique(wanted.begin(), wanted.end()), wanted.end());

    v1::CreateSessionRequest create;
    create.set_name(
        ("sweep " + plan_.name + " " + plan_.points[static_cast<std::size_t>(group.points[0])].id)
            .substr(0, 128));
    create.set_rig(PrivateDaemon::AbsoluteRigSpec(plan_.train_rig));
    *create.mutable_spec() =
        ParseTuningSpecJson(group.spec.dump(), "plan group " + std::to_string(group_index));
    ReadLocalPenaltyTable(create.mutable_spec());
    create.set_start(true);
    create.set_wait_for_rig(true);
    create.set_checkpoint_interval(plan_.checkpoint_interval);
    v1::Session session;
    {
      auto context = connection_.NewContext(kUnaryTimeoutS);
      connection_.Check(connection_.stub().CreateSession(context.get(), create, &session),
                        "CreateSession");
    }
    const std::string id = session.id();
    Say(tag + ": session " + id + " (" + group.spec.dump() + ")");
    const json resolved = json::parse(ToJson(session.resolved_spec()));
    std::map<std::tuple<int, int, int>, v1::EvaluateResponse> evaluated;
    std::set<int> written;
    // Checkpoint points are evaluated as their checkpoint arrives, so a long
    // session that is cut short keeps the points it reached.
    Kept kept;
    auto on_checkpoint = [&](int at, const std::map<int, v1::IterationEvent>& so_far) {
      std::optional<Cumulative> cost = CostAt(so_far, at);
      if (!cost) return;  // an iteration event is missing: wait for the recorded history
      const v1::Session now = GetSession(id);
      for (int p : todo) {
        const sltune::sweep::Point& point = plan_.points[static_cast<std::size_t>(p)];
        if (point.checkpoint != at) continue;
        WritePoint(point, at, kept.at(at), *cost, cost->captures, now, resolved, &evaluated, tag);
        written.insert(p);
      }
    };
    Follow(id, wanted, &kept, on_checkpoint);
    session = GetSession(id);
    if (session.state() != v1::SESSION_STATE_FINISHED)
      throw CommandError(
          ExitCodeForSessionState(session.state()),
          "session " + id + " ended " + StateName(session.state()) + ": " + session.error());
    for (int c : wanted)
      if (!kept.count(c))
        throw CommandError(ExitCode::kNotFound, "session " + id +
                                                    ": no checkpoint event at iteration " +
                                                    std::to_string(c) + " was seen");
    // The recorded history (complete: the session has ended, and its history
    // fits the queue) gives the costs up to any iteration.
    const std::map<int, v1::IterationEvent> history = Follow(id, {}, nullptr);
    const std::optional<Cumulative> total = CostAt(history, session.iteration());
    if (!total)
      throw CommandError(ExitCode::kServerError,
                         "session " + id + ": an iteration is missing from its recorded history");
    Say(tag + ": session " + id + " FINISHED: " + std::to_string(session.iteration()) +
        " iterations, " + std::to_string(session.captures()) + " captures, compute " +
        FormatDuration(total->compute_s) + ", elapsed " + FormatDuration(session.elapsed_s()));
    kept[session.iteration()] = {GetPatterns(id, ""), FetchDecoder(connection_, id, "")};
    for (int p : todo) {
      if (written.count(p)) continue;
      const sltune::sweep::Point& point = plan_.points[static_cast<std::size_t>(p)];
      const int done = point.checkpoint > 0 ? point.checkpoint : session.iteration();
      const Cumulative at = *CostAt(history, done);
      const long long captures = done == session.iteration() ? session.captures() : at.captures;
      WritePoint(point, done, kept.at(done), at, captures, session, resolved, &evaluated, tag);
    }
  }

  // Costs summed over iterations 0 .. done-1; nullopt when one is missing.
  static std::optional<Cumulative> CostAt(const std::map<int, v1::IterationEvent>& events,
                                          int done) {
    Cumulative sum;
    for (int i = 0; i < done; ++i) {
      auto it = events.find(i);
      if (it == events.end()) return std::nullopt;
      sum.captures = it->second.captures();
      sum.capture_s += it->second.times().capture_s();
      sum.jacobian_s += it->second.times().jacobian_s();
      sum.ground_truth_s += it->second.times().ground_truth_s();
      sum.compute_s += it->second.times().compute_s();
    }
    return sum;
  }

  void WritePoint(const sltune::sweep::Point& point, int done,
                  const std::pair<v1::PatternSet, v1::DecoderWeights>& result_set,
                  const Cumulative& at, long long captures, const v1::Session& session,
                  const json& resolved,
                  std::map<std::tuple<int, int, int>, v1::EvaluateResponse>* evaluated,
                  const std::string& tag) {
    const auto& [patterns, decoder] = result_set;
    const auto key = std::make_tuple(done, point.min_column, point.max_column);
    if (!evaluated->count(key))
      (*evaluated)[key] = Evaluate(patterns, decoder, point.min_column, point.max_column);
    const v1::EvaluateResponse& result = evaluated->at(key);
    json out = {
        {"id", point.id},
        {"factor", point.factor},
        {"family", point.family},
        {"value", point.value},
        {"group", point.group},
        {"slice", slice_.ToString()},
        {"plan_hash", plan_.hash},
        {"session_id", session.id()},
        {"train_rig", plan_.train_rig},
        {"test_rig", plan_.test_rig},
        {"iterations", done},
        {"num_patterns", patterns.num_patterns()},
        {"decoder", decoder.kind()},
        {"min_column", point.min_column},
        {"max_column", point.max_column},
        {"metrics", MetricsJson(result.metrics())},
        {"truth", result.truth()},
        {"cost",
         {{"captures", captures},
          {"capture_rate_hz", plan_.capture_rate_hz},
          {"rig_time_s", static_cast<double>(captures) / plan_.capture_rate_hz},
          {"compute_s", at.compute_s},
          {"capture_phase_s", at.capture_s},
          {"jacobian_phase_s", at.jacobian_s},
          {"ground_truth_phase_s", at.ground_truth_s},
          {"decode_s_per_frame", result.decode_s()},
          {"eval_capture_s", result.capture_s()},
          {"decode_repeats", std::max(1, options_.decode_repeats)}}},
        {"session_elapsed_s", session.elapsed_s()},
        {"session_iterations", session.total_iterations()},
        {"warning", session.warning()},
        {"state_reason", session.state_reason()},
        {"patterns_contrast", PatternContrast(patterns)},
        {"resolved_spec", resolved},
        {"finished_unix_ms", UnixMs()},
    };
    WriteFile(ResultPath(point), out.dump(2) + "\n");
    char line[256];
    std::snprintf(line, sizeof line,
                  "%s: %.1f%% no error, %.1f%% within 1, mean %.2f columns; %lld captures, decode "
                  "%.3f s/frame",
                  point.id.c_str(), 100 * result.metrics().exact(),
                  100 * result.metrics().within1(), result.metrics().mean_abs_error(), captures,
                  result.decode_s());
    Say(tag + ": " + line);
  }

  const Plan& plan_;
  const RunOptions& options_;
  Slice slice_;
  Connection& connection_;
  std::vector<int> groups_;
  std::atomic<std::size_t> next_{0};
  std::mutex print_mutex_;
  int failures_ = 0;
  bool told_termination_ = false;  // under print_mutex_
  std::string first_error_;
  ExitCode first_code_ = ExitCode::kOk;
};

}  // namespace

void RunSweep(const GlobalOptions& globals, const RunOptions& options) {
  if (options.parallel < 1 || options.parallel > 64)
    throw CommandError(ExitCode::kUsage,
                       "--parallel must be in [1, 64], got " + std::to_string(options.parallel));
  if (options.decode_repeats < 1 || options.decode_repeats > 20)
    throw CommandError(ExitCode::kUsage, "--decode-repeats must be in [1, 20], got " +
                                             std::to_string(options.decode_repeats));
  const Slice slice = ParseSliceFlag(options.slice);
  const Plan plan = LoadPlan(options.plan_file, options.iterations_scale);

  // The output directory belongs to one plan and one slice.
  const auto plan_path = options.out / "plan.json", slice_path = options.out / "slice.json";
  MakeDirectory(options.out / sltune::sweep::kPointsDir);
  const bool holds_references = slice.index == sltune::sweep::kReferenceSlice;
  if (holds_references && !plan.references.empty())
    MakeDirectory(options.out / sltune::sweep::kReferencesDir);
  if (std::filesystem::exists(plan_path)) {
    const Plan existing = ValueOrThrow(
        sltune::sweep::ParsePlan(ParseJsonText(ReadFile(plan_path), plan_path.string()),
                                 plan_path.string(), 1, ApiSpecCheck()));
    if (existing.hash != plan.hash)
      throw CommandError(ExitCode::kInvalid,
                         options.out.string() + " holds results of another plan (" + existing.name +
                             ", " + existing.hash + "; this one is " + plan.hash +
                             "): give another --out");
  }
  if (std::filesystem::exists(slice_path)) {
    const json existing = ParseJsonText(ReadFile(slice_path), slice_path.string());
    if (existing.value("slice", "") != slice.ToString())
      throw CommandError(ExitCode::kInvalid, options.out.string() + " holds slice " +
                                                 existing.value("slice", "?") + ", not " +
                                                 slice.ToString() + ": give another --out");
  }
  WriteFile(plan_path, sltune::sweep::PlanToJson(plan).dump(2) + "\n");
  std::vector<int> groups;
  json point_ids = json::array();
  for (int g = 0; g < static_cast<int>(plan.groups.size()); ++g)
    if (slice.Holds(g)) groups.push_back(g);
  std::vector<int> references;  // indices into plan.references that this run evaluates
  if (holds_references)
    for (int r = 0; r < static_cast<int>(plan.references.size()); ++r) references.push_back(r);
  const bool partial = !options.only.empty();
  if (partial) {
    std::vector<int> chosen;
    references.clear();
    for (const std::string& id : options.only) {
      if (const int r = plan.FindReference(id); r >= 0) {
        if (!holds_references)
          throw CommandError(ExitCode::kUsage, "--only: reference \"" + id +
                                                   "\" is run by slice 0/n, not " +
                                                   slice.ToString());
        references.push_back(r);
        continue;
      }
      const int p = plan.FindPoint(id);
      if (p < 0)
        throw CommandError(ExitCode::kUsage,
                           "--only: no point or reference \"" + id + "\" in the plan");
      const int g = plan.points[static_cast<std::size_t>(p)].group;
      if (!slice.Holds(g))
        throw CommandError(ExitCode::kUsage,
                           "--only: point \"" + id + "\" is not in slice " + slice.ToString());
      if (std::find(chosen.begin(), chosen.end(), g) == chosen.end()) chosen.push_back(g);
    }
    groups = chosen;
  }
  for (int p : plan.PointsOf(slice))
    point_ids.push_back(plan.points[static_cast<std::size_t>(p)].id);
  json reference_ids = json::array();
  if (holds_references)
    for (const sltune::sweep::Reference& r : plan.references) reference_ids.push_back(r.id);
  const long long started = UnixMs();
  json earlier_runs = json::array();  // a resumed slice keeps the wall time of its earlier runs
  if (std::filesystem::exists(slice_path)) {
    const json existing = ParseJsonText(ReadFile(slice_path), slice_path.string());
    if (existing.contains("runs") && existing["runs"].is_array()) earlier_runs = existing["runs"];
  }
  json slice_json = {{"format", "sltune-sweep-slice"},
                     {"version", 1},
                     {"plan_hash", plan.hash},
                     {"slice", slice.ToString()},
                     {"points", point_ids},
                     {"references", reference_ids},
                     {"parallel", options.parallel},
                     {"started_unix_ms", started},
                     {"complete", false},
                     {"host_cpus", report::CoreCount()},
                     {"host_cpu_model", report::CpuModel()},
                     {"load_start", LoadAverage()},
                     {"scheduler", sltune::sweep::SchedulerFromEnvironment()}};
  slice_json["runs"] = earlier_runs;
  if (!partial || !std::filesystem::exists(slice_path))
    WriteFile(slice_path, slice_json.dump(2) + "\n");

  ConnectionOptions connection_options = globals.ToConnectionOptions();
  auto connection = Connection::Open(connection_options);
  std::unique_ptr<PrivateDaemon> daemon;
  if (!connection->Ping(2.0)) {
    std::printf("No sltuned answers at %s: starting a private one (max_running_virtual %d).\n",
                connection_options.server.c_str(), options.parallel);
    std::vector<std::string> flags = {"--max-running-virtual", std::to_string(options.parallel)};
    for (std::string& flag : PrivateDaemon::SceneDirFlags({plan.train_rig, plan.test_rig}))
      flags.push_back(std::move(flag));
    daemon = PrivateDaemon::Start("sweep", flags, 60.0);
    connection_options.server = daemon->address();
    connection = Connection::Open(connection_options);
  } else {
    std::printf(
        "Using sltuned at %s (its max_running_virtual limits how many sessions run at once).\n",
        connection_options.server.c_str());
  }
  std::printf(
      "Sweep %s (%s): slice %s, %zu of %zu sessions, %zu of %zu points, %zu of %zu reference "
      "codes, %d in flight; results in %s\n",
      plan.name.c_str(), plan.hash.c_str(), slice.ToString().c_str(), groups.size(),
      plan.groups.size(), point_ids.size(), plan.points.size(), references.size(),
      plan.references.size(), options.parallel, options.out.string().c_str());
  std::fflush(stdout);
  const double t0 = Now();
  Runner runner(plan, options, slice, *connection);
  runner.RunReferences(references);
  const int failures = runner.Run(groups);
  const double wall = Now() - t0;
  int done = 0, references_done = 0;
  for (int p : plan.PointsOf(slice))
    if (std::filesystem::exists(options.out / sltune::sweep::kPointsDir /
                                (plan.points[static_cast<std::size_t>(p)].id + ".json")))
      ++done;
  if (holds_references)
    for (const sltune::sweep::Reference& r : plan.references)
      if (std::filesystem::exists(ReferencePath(options.out, r))) ++references_done;
  if (partial) {
    std::printf("Ran %zu session(s) of slice %s (--only) in %s.\n", groups.size(),
                slice.ToString().c_str(), FormatDuration(Now() - t0).c_str());
    if (failures > 0)
      throw CommandError(
          runner.first_code(),
          std::to_string(failures) + " session(s) or reference(s) failed; first: " +
              runner.first_error());
    return;
  }
  slice_json["finished_unix_ms"] = UnixMs();
  slice_json["load_end"] = LoadAverage();
  earlier_runs.push_back({{"started_unix_ms", started},
                          {"wall_s", wall},
                          {"parallel", options.parallel},
                          {"scheduler", slice_json["scheduler"]}});
  double total_wall = 0;
  for (const json& run : earlier_runs) total_wall += run.value("wall_s", 0.0);
  slice_json["runs"] = earlier_runs;
  slice_json["wall_s"] = total_wall;
  slice_json["complete"] = done == static_cast<int>(point_ids.size()) &&
                          references_done == static_cast<int>(reference_ids.size());
  WriteFile(slice_path, slice_json.dump(2) + "\n");
  std::printf("Slice %s: %d of %zu points", slice.ToString().c_str(), done, point_ids.size());
  if (!reference_ids.empty())
    std::printf(" and %d of %zu references", references_done, reference_ids.size());
  std::printf(" done in %s.\n", FormatDuration(wall).c_str());
  if (failures > 0)
    throw CommandError(runner.first_code(), std::to_string(failures) +
                                                " session(s) or reference(s) failed (rerun to retry "
                                                "them; done points are kept); first: " +
                                                runner.first_error());
}

}  // namespace sltune::client::sweep
