// rigs, start, ls, status, watch, pause, resume, stop, rm, checkpoints, version.
#include <algorithm>
#include <cstdio>
#include <ctime>
#include <map>
#include <optional>

#include "commands.h"
#include "sltune/client/exit_codes.h"
#include "sltune/client/formats.h"
#include "sltune/client/spec.h"
#include "sltune/client/terminal.h"
#include "sltune/client/version.h"
#include "sltune/client/watch.h"
#include "printed.h"
#include "sltune/core/limits.h"
#include "termination.h"
#include "sltune/version.h"

namespace sltune::client {
namespace {

void PrintJson(const google::protobuf::Message& message) { std::printf("%s\n", ToJson(message, true).c_str()); }

std::string LocalTime(std::int64_t unix_ms) {
  return unix_ms <= 0 ? "-" : PrintedTime(unix_ms, "%Y-%m-%d %H:%M:%S", /*utc=*/false);
}

void PrintSessionStatus(const v1::Session& s) {
  std::vector<std::vector<std::string>> rows = {
      {"id", s.id()},
      {"name", s.name()},
      {"rig", s.rig()},
      {"state", StateName(s.state())},
      {"iteration", std::to_string(s.iteration()) + " of " + std::to_string(s.total_iterations())},
      {"loss", s.iteration() > 0 ? Printed("%.5f", s.last_loss()) : "-"},
      {"elapsed", FormatDuration(s.elapsed_s())},
      {"eta", FormatDuration(s.eta_s())},
      {"captures", std::to_string(s.captures())},
      {"last checkpoint", s.last_checkpoint_iteration() >= 0
                              ? "iteration " + std::to_string(s.last_checkpoint_iteration())
                              : std::string("none")},
      {"checkpoint every", std::to_string(s.checkpoint_interval()) + " iterations"},
      {"created", LocalTime(s.created_unix_ms())},
      {"updated", LocalTime(s.updated_unix_ms())},
  };
  if (s.has_last_metrics() && s.last_metrics().valid_pixels() > 0) {
    const v1::Metrics& m = s.last_metrics();
    rows.push_back({"held-out", Printed("%.1f%% exact", 100 * m.exact()) + Printed(", %.1f%% within 1", 100 * m.within1()) +
                                    Printed(", mean error %.2f columns", m.mean_abs_error())});
  }
  if (s.capture_seconds() > 0)  // the rig's counters (Session.capture_rate_hz ...)
    rows.push_back({"capture rate", Printed("%.2f images/s", s.capture_rate_hz()) + Printed(" over %.1f s capturing", s.capture_seconds()) +
                                        ", " + std::to_string(s.dropped_frames()) + " frames dropped, " +
                                        std::to_string(s.retried_frames()) + " captured again"});
  if (s.expected_cost().captures() > 0) {  // docs/presets.md
    const v1::CostEstimate& c = s.expected_cost();
    rows.push_back({"expected", std::to_string(c.captures()) + " captures, " + Printed("%.1f rig minutes", c.rig_s() / 60.0) +
                                    Printed(" at %g Hz", c.capture_rate_hz()) +
                                    (c.budget_note().empty() ? std::string() : " (" + c.budget_note() + ")")});
  }
  if (s.state() == v1::SESSION_STATE_QUEUED) rows.push_back({"queue position", std::to_string(s.queue_position())});
  if (s.checkpoint_failures() > 0)
    rows.push_back({"checkpoint failures", std::to_string(s.checkpoint_failures()) + " in a row"});
  if (s.state_dir_free_bytes() > 0)  // 0: an older daemon, which does not say
    rows.push_back({"disk free", Printed("%.1f MiB", static_cast<double>(s.state_dir_free_bytes()) / (1 << 20)) +
                                     " in the state directory's file system"});
  if (!s.state_reason().empty()) rows.push_back({"state reason", s.state_reason()});
  if (!s.error().empty()) rows.push_back({"error", s.error()});
  if (!s.warning().empty()) rows.push_back({"warning", s.warning()});
  const v1::TuningSpec& spec = s.resolved_spec();
  rows.push_back({"spec", "K " + std::to_string(spec.num_patterns()) + ", " + spec.penalty() + ", " + spec.decoder() +
                              ", lr " + Printed("%g", spec.learning_rate()) + ", tau " + Printed("%g", spec.tau())});
  std::printf("%s", RenderTable(rows).c_str());
}

// What Ctrl-C (or SIGTERM, SIGHUP) while following a session ends: the CLI,
// never the session, which the daemon runs on. Said on stderr, so that nobody
// takes the silence for a stopped session.
std::string DetachNotice(const std::string& id) {
  return "sltune: detached from session " + id + ": the session is still running (`sltune stop " + id +
         "` stops it, `sltune watch " + id + "` follows it again)\n";
}

// Watches to the end and turns the outcome into the exit: FINISHED returns,
// FAILED / STOPPED throw with the daemon's reason.
void WatchToEnd(Connection& connection, const std::string& id, int from_iteration, bool json,
                std::optional<double> max_iteration_rate_hz = std::nullopt) {
  const std::string notice = DetachNotice(id);
  TerminationCleanup detach([&notice] {
    std::fputs(notice.c_str(), stderr);
    std::fflush(stderr);
  });
  WatchOptions options;
  options.from_iteration = from_iteration;
  options.max_iteration_rate_hz = max_iteration_rate_hz;
  options.style = FollowStyle(json, StdoutIsTerminal());
  if (options.style == WatchStyle::kLive && from_iteration < 0) options.from_iteration = 0;  // the plot's history
  const WatchResult result = WatchSession(connection, id, options, stdout);
  const ExitCode code = ExitCodeForSessionState(result.session.state());
  if (code != ExitCode::kOk) {
    std::string reason = result.session.error();
    throw CommandError(code, "session " + id + " ended " + StateName(result.session.state()) +
                                 (reason.empty() ? std::string() : ": " + reason));
  }
  if (!json) std::printf("session %s %s\n", id.c_str(), StateName(result.session.state()).c_str());
}

std::vector<v1::SessionState> ParseStates(const std::vector<std::string>& names) {
  std::vector<v1::SessionState> states;
  for (std::string name : names) {
    std::transform(name.begin(), name.end(), name.begin(), [](unsigned char c) { return std::toupper(c); });
    v1::SessionState state;
    if (!v1::SessionState_Parse("SESSION_STATE_" + name, &state) && !v1::SessionState_Parse(name, &state))
      throw CommandError(ExitCode::kUsage, "--state " + name +
                                               ": expected created, queued, running, paused, stopped, finished, "
                                               "failed or interrupted");
    states.push_back(state);
  }
  return states;
}

// `sltune version`: the daemon's release and API.
void AddVersionCommand(CLI::App& app, const std::shared_ptr<GlobalOptions>& globals) {
  CLI::App* version = app.add_subcommand("version", "the daemon's release and API");
  version->callback([globals] {
    auto connection = globals->Connect();
    auto context = connection->NewContext(kUnaryTimeoutS);
    v1::VersionInfo info;
    connection->Check(connection->stub().GetVersion(context.get(), {}, &info), "GetVersion");
    if (globals->json) {
      PrintJson(info);
    } else {
      std::printf("server %s at %s\nclient sltune " SLTUNE_VERSION " (api sltune.v1)\n", FormatVersion(info).c_str(),
                  connection->address().c_str());
    }
  });
}

// `sltune rigs SPEC`: one rig, a line per fact (docs/cli.md lists them).
std::string DescribeRig(const v1::RigInfo& rig) {
  std::string state = v1::RigState_Name(rig.state());
  state = state.substr(std::min(state.size(), std::string("RIG_STATE_").size()));
  std::string queued;
  for (const std::string& id : rig.queued_sessions()) queued += (queued.empty() ? "" : ", ") + id;
  const std::vector<std::vector<std::string>> rows = {
      {"rig", rig.spec()},
      {"kind", rig.kind()},
      {"simulated", rig.simulated() ? "yes (the simulator's images)" : "no"},
      {"scheduling", rig.is_virtual() ? "virtual: runs concurrently with other sessions" : "one session at a time"},
      {"projector", std::to_string(rig.projector_columns()) + " columns (N) x " + std::to_string(rig.projector_rows()) +
                        " rows"},
      {"camera", std::to_string(rig.camera_width()) + " x " + std::to_string(rig.camera_height()) + ", " +
                     std::to_string(rig.bit_depth()) + " bit"},
      {"rows", rig.supports_rows() ? "supported (patterns along rows: calibration works)"
                                   : "not supported (no calibration)"},
      {"scripted poses", std::to_string(rig.scripted_poses())},
      {"set-up", std::string(rig.supports_setup_frames() ? "frames and preview" : "no set-up frames") + ", " +
                     (rig.supports_exposure() ? "exposure settable" : "no exposure control")},
      {"state", state},
      {"holder", rig.holder().empty() ? "-" : rig.holder()},
      {"queued", queued.empty() ? "-" : queued}};
  return RenderTable(rows);
}

// `sltune rigs [SPEC] [--discover]`: the rigs the daemon can use, or one
// described; with --discover also the cameras on the daemon's host.
void AddRigsCommand(CLI::App& app, const std::shared_ptr<GlobalOptions>& globals) {
  CLI::App* rigs = app.add_subcommand("rigs", "list the rigs the daemon can use, or describe one");
  auto rig_spec = std::make_shared<std::string>();
  auto discover = std::make_shared<bool>(false);
  rigs->add_option("spec", *rig_spec, "describe this rig (e.g. sim:board); opens it if the daemon has not yet");
  rigs->add_flag("--discover", *discover,
                 "also list the cameras on the daemon's host (GenICam, V4L2, libcamera) with the spec that names "
                 "each (takes a second or two)");
  rigs->callback([globals, rig_spec, discover] {
    if (*discover && !rig_spec->empty()) throw CommandError(ExitCode::kUsage, "--discover lists every rig: give no SPEC");
    auto connection = globals->Connect();
    auto context = connection->NewContext(kUnaryTimeoutS);
    v1::ListRigsResponse response;
    if (rig_spec->empty()) {
      v1::ListRigsRequest request;
      request.set_discover_cameras(*discover);
      connection->Check(connection->stub().ListRigs(context.get(), request, &response), "ListRigs");
    } else {
      v1::GetRigRequest request;
      request.set_spec(*rig_spec);
      connection->Check(connection->stub().GetRig(context.get(), request, response.add_rigs()), "GetRig " + *rig_spec);
    }
    if (globals->json) {
      if (rig_spec->empty()) PrintJson(response); else PrintJson(response.rigs(0));
      return;
    }
    if (!rig_spec->empty()) {
      std::printf("%s", DescribeRig(response.rigs(0)).c_str());
      return;
    }
    std::vector<std::vector<std::string>> rows = {{"RIG", "KIND", "N", "CAMERA", "BITS", "STATE", "HOLDER", "QUEUED"}};
    for (const v1::RigInfo& rig : response.rigs()) {
      std::string state = v1::RigState_Name(rig.state());
      state = state.substr(std::min(state.size(), std::string("RIG_STATE_").size()));
      rows.push_back({rig.spec(), rig.kind() + (rig.is_virtual() ? " (virtual)" : ""),
                      std::to_string(rig.projector_columns()),
                      std::to_string(rig.camera_width()) + "x" + std::to_string(rig.camera_height()),
                      std::to_string(rig.bit_depth()), state, rig.holder().empty() ? "-" : rig.holder(),
                      std::to_string(rig.queued_sessions_size())});
    }
    std::printf("%s", RenderTable(rows).c_str());
    if (!*discover) return;
    std::vector<std::vector<std::string>> cameras = {{"CAMERA", "KIND", "SPEC", "DESCRIPTION"}};
    for (const v1::DiscoveredCamera& camera : response.cameras())
      cameras.push_back({camera.id(), camera.kind(), camera.kind() + ":" + camera.id() + "?...", camera.description()});
    std::printf("\n%s", cameras.size() > 1 ? RenderTable(cameras).c_str() : "no camera found on the daemon's host\n");
    for (const std::string& note : response.discovery_notes()) std::printf("note: %s\n", note.c_str());
  });
}

// `sltune start`: create a session and start it, or start an existing one again.
void AddStartCommand(CLI::App& app, const std::shared_ptr<GlobalOptions>& globals) {
  struct StartOptions {
    std::string id, rig, name, spec_file;
    int checkpoint_interval = 0;
    bool no_start = false, wait = false, wait_for_rig = false, dry_run = false;
    std::map<std::string, std::string> fields;  // TuningSpec field -> flag text
    std::string from;                           // --from SESSION[:CHECKPOINT] | FILE
  };
  auto start_options = std::make_shared<StartOptions>();
  CLI::App* start = app.add_subcommand(
      "start", "create a tuning session and start it (--rig, spec flags), or start an existing one again (ID)");
  start->add_option("id", start_options->id,
                    "start this CREATED, STOPPED, INTERRUPTED or FAILED session instead (it continues from its last "
                    "checkpoint)");
  start->add_option("--rig", start_options->rig, "the rig to tune, e.g. sim:board (see `sltune rigs`)");
  start->add_option("--name", start_options->name, "a name for people (default: the id)");
  start->add_option("--spec", start_options->spec_file,
                    "JSON file of a TuningSpec (proto3 JSON mapping); flags given too override its fields")
      ->check(CLI::ExistingFile);
  start->add_option("--checkpoint-interval", start_options->checkpoint_interval,
                    "checkpoint every N iterations (daemon default 50); a crash loses at most N")
      ->check(CLI::Range(core::kIntervalRange.lo, core::kIntervalRange.hi));
  start->add_flag("--no-start", start_options->no_start, "only create it (state CREATED); start it later with `start ID`");
  start->add_flag("--wait", start_options->wait, "then watch it to the end; exit with its outcome (as `watch`)");
  start->add_flag("--wait-for-rig", start_options->wait_for_rig,
                  "queue when a physical rig is busy (default: refuse with FAILED_PRECONDITION)");
  start->add_flag("--dry-run", start_options->dry_run,
                  "only print the expected cost (captures, rig minutes, compute) and the resolved spec; create nothing");
  start->add_option("--from", start_options->from,
                    "warm start: SESSION[:CHECKPOINT] (its patterns and decoder; CHECKPOINT an id or an iteration) or a "
                    "pattern file (docs/pattern-format.md); K and N must match");
  for (const std::string& field : TuningSpecFieldNames()) {
    const auto help = SpecFlagHelp().find(field);
    CLI::Option* option = start->add_option_function<std::string>(
        SpecFlagNames(field),
        [start_options, field](const std::string& value) {
          // A bare boolean flag (--until-converged) means true.
          start_options->fields[field] = value.empty() && IsBoolSpecField(field) ? "true" : value;
        },
        "spec." + field + (help == SpecFlagHelp().end() ? std::string(" (see tuner.proto)") : ": " + help->second));
    if (IsBoolSpecField(field)) option->expected(0, 1);
  }
  start->callback([globals, start_options] {
    const bool creates = !start_options->rig.empty() || !start_options->spec_file.empty() ||
                         !start_options->fields.empty() || !start_options->name.empty() || start_options->no_start ||
                         start_options->checkpoint_interval > 0 || start_options->dry_run ||
                         !start_options->from.empty();
    if (!start_options->id.empty()) {
      if (creates) throw CommandError(ExitCode::kUsage, "start ID takes no --rig, --spec, --from, --dry-run or spec flags");
      auto connection = globals->Connect();
      const v1::Session session = CallSession(*connection, "StartSession", start_options->id);
      if (globals->json && !start_options->wait) {
        PrintJson(session);
        return;
      }
      if (StartPrintsSessionLine(globals->json, start_options->wait, StdoutIsTerminal()))
        std::printf("session %s: %s at iteration %d\n", session.id().c_str(), StateName(session.state()).c_str(),
                    session.iteration());
      std::fflush(stdout);
      if (start_options->wait) WatchToEnd(*connection, session.id(), -1, globals->json);
      return;
    }
    if (start_options->rig.empty()) throw CommandError(ExitCode::kUsage, "start: --rig is required (or a session ID)");
    v1::CreateSessionRequest request;
    request.set_rig(start_options->rig);
    request.set_name(start_options->name);
    if (!start_options->spec_file.empty())
      *request.mutable_spec() = ParseTuningSpecJson(ReadFile(start_options->spec_file), start_options->spec_file);
    for (const auto& [field, value] : start_options->fields) SetTuningSpecField(request.mutable_spec(), field, value);
    ReadLocalPenaltyTable(request.mutable_spec());  // a --spec file's "table:FILE" too
    request.set_start(!start_options->no_start);
    request.set_wait_for_rig(start_options->wait_for_rig);
    if (start_options->checkpoint_interval > 0) request.set_checkpoint_interval(start_options->checkpoint_interval);
    if (!start_options->from.empty()) *request.mutable_warm_start() = WarmStartFrom(start_options->from);
    auto connection = globals->Connect();
    // The expected cost, before anything starts (docs/presets.md). --json
    // keeps stdout one object: the estimate for --dry-run, else the Session,
    // whose expected_cost holds the same numbers.
    if (start_options->dry_run || !globals->json) {
      v1::EstimateCostRequest estimate_request;
      estimate_request.set_rig(request.rig());
      *estimate_request.mutable_spec() = request.spec();
      if (request.has_warm_start()) *estimate_request.mutable_warm_start() = request.warm_start();
      v1::EstimateCostResponse estimate;
      auto estimate_context = connection->NewContext(kUnaryTimeoutS);
      const grpc::Status estimated = connection->stub().EstimateCost(estimate_context.get(), estimate_request, &estimate);
      if (estimated.error_code() == grpc::StatusCode::UNIMPLEMENTED && !start_options->dry_run) {
        std::fprintf(stderr, "sltune: warning: the daemon has no EstimateCost (an older sltuned): no expected cost\n");
      } else {
        connection->Check(estimated, "EstimateCost");
        if (globals->json) {
          PrintJson(estimate);
        } else {
          std::printf("%s\n", FormatCostEstimate(estimate.cost()).c_str());
          if (start_options->dry_run) {
            const v1::TuningSpec& r = estimate.resolved_spec();
            std::printf("resolved: %d iterations + %d refinement, %s at learning rate %g, jacobian every %d, ground truth "
                        "every %d%s%s (rig %s, N %d)\n",
                        r.iterations(), r.refinement_iterations(),
                        r.optimizer() == v1::OPTIMIZER_KIND_ADAM ? "adam" : "rmsprop", r.learning_rate(),
                        r.jacobian_interval(), r.ground_truth_interval(),
                        r.jacobian_change() > 0 ? Printed(" (or at %g RMS pattern change)", r.jacobian_change()).c_str() : "",
                        r.until_converged() ? ", or fewer: until converged" : "", estimate.rig().spec().c_str(),
                        estimate.rig().projector_columns());
          }
        }
        std::fflush(stdout);
      }
      if (start_options->dry_run) return;
    }
    auto context = connection->NewContext(kUnaryTimeoutS);
    v1::Session session;
    connection->Check(connection->stub().CreateSession(context.get(), request, &session), "CreateSession");
    if (globals->json && !start_options->wait) {
      PrintJson(session);
      return;
    }
    if (StartPrintsSessionLine(globals->json, start_options->wait, StdoutIsTerminal()))
      std::printf("session %s on %s: %s, %d iterations\n", session.id().c_str(), session.rig().c_str(),
                  StateName(session.state()).c_str(), session.total_iterations());
    if (!session.warning().empty())
      std::fprintf(stderr, "sltune: warning: %s\n", TerminalSafe(session.warning()).c_str());
    std::fflush(stdout);
    if (start_options->wait) WatchToEnd(*connection, session.id(), -1, globals->json);
  });
}

// `sltune status|pause|resume|stop ID`: the verbs that take a session id and return the session.
void AddSessionVerbCommands(CLI::App& app, const std::shared_ptr<GlobalOptions>& globals) {
  struct VerbOptions {
    std::string id;
  };
  auto add_verb = [&](const char* name, const char* rpc, const char* help) {
    auto options = std::make_shared<VerbOptions>();
    CLI::App* verb = app.add_subcommand(name, help);
    verb->add_option("id", options->id, "session id")->required();
    const std::string rpc_name = rpc;
    verb->callback([globals, options, rpc_name] {
      auto connection = globals->Connect();
      const v1::Session session = CallSession(*connection, rpc_name, options->id);
      if (globals->json) {
        PrintJson(session);
      } else if (rpc_name == "GetSession") {
        PrintSessionStatus(session);
      } else if (rpc_name == "PauseSession" && session.state() == v1::SESSION_STATE_RUNNING) {
        std::printf("session %s: pausing: iteration %d is still running and the session pauses when it ends "
                    "(`sltune status %s` shows PAUSED then)\n",
                    session.id().c_str(), session.iteration() + 1, session.id().c_str());
      } else {
        std::printf("session %s: %s at iteration %d\n", session.id().c_str(), StateName(session.state()).c_str(),
                    session.iteration());
      }
    });
  };
  add_verb("status", "GetSession", "a session's state, progress, metrics and spec");
  add_verb("pause", "PauseSession", "pause a running session between iterations (it keeps its rig)");
  add_verb("resume", "ResumeSession", "resume a paused session");
  add_verb("stop", "StopSession", "stop a session after writing a checkpoint (start it again with `start ID`)");
}

// `sltune rm ID`: delete a finished session with its files.
void AddRmCommand(CLI::App& app, const std::shared_ptr<GlobalOptions>& globals) {
  auto rm_id = std::make_shared<std::string>();
  CLI::App* rm = app.add_subcommand("rm", "delete a session that is not queued, running or paused, with its files");
  rm->add_option("id", *rm_id, "session id")->required();
  rm->callback([globals, rm_id] {
    auto connection = globals->Connect();
    auto context = connection->NewContext(kUnaryTimeoutS);
    v1::SessionRequest request;
    request.set_session_id(*rm_id);
    v1::DeleteSessionResponse response;
    connection->Check(connection->stub().DeleteSession(context.get(), request, &response), "DeleteSession " + *rm_id);
    if (globals->json) std::printf("{\"deleted\": \"%s\"}\n", rm_id->c_str());
    else std::printf("removed %s\n", rm_id->c_str());
  });
}

// `sltune ls`: the sessions, newest first.
void AddLsCommand(CLI::App& app, const std::shared_ptr<GlobalOptions>& globals) {
  auto ls_states = std::make_shared<std::vector<std::string>>();
  CLI::App* ls = app.add_subcommand("ls", "list sessions, newest first");
  ls->add_option("--state", *ls_states, "only sessions in these states (running, finished, ...); repeatable");
  ls->callback([globals, ls_states] {
    v1::ListSessionsRequest request;
    for (v1::SessionState state : ParseStates(*ls_states)) request.add_states(state);
    auto connection = globals->Connect();
    auto context = connection->NewContext(kUnaryTimeoutS);
    v1::ListSessionsResponse response;
    connection->Check(connection->stub().ListSessions(context.get(), request, &response), "ListSessions");
    if (globals->json) {
      PrintJson(response);
      return;
    }
    std::vector<std::vector<std::string>> rows = {{"ID", "NAME", "RIG", "STATE", "ITERATION", "LOSS", "ETA", "UPDATED"}};
    for (const v1::Session& s : response.sessions())
      rows.push_back({s.id(), s.name(), s.rig(), StateName(s.state()),
                      std::to_string(s.iteration()) + "/" + std::to_string(s.total_iterations()),
                      s.iteration() > 0 ? Printed("%.4f", s.last_loss()) : "-", FormatDuration(s.eta_s()),
                      LocalTime(s.updated_unix_ms())});
    std::printf("%s", RenderTable(rows).c_str());
  });
}

// `sltune watch ID`: follow a session to its end.
void AddWatchCommand(CLI::App& app, const std::shared_ptr<GlobalOptions>& globals) {
  struct WatchCommandOptions {
    std::string id;
    int from = -1;
    bool from_given = false;
    double max_rate_hz = 0;
  };
  auto watch_options = std::make_shared<WatchCommandOptions>();
  CLI::App* watch = app.add_subcommand(
      "watch", "follow a session: progress bar, loss plot and metrics (plain lines when not a terminal); exits with "
               "the session's outcome");
  watch->add_option("id", watch_options->id, "session id")->required();
  CLI::Option* from = watch->add_option("--from", watch_options->from,
                                        "replay the history from this iteration first (default: 0 on a terminal, for "
                                        "the plot; live events only otherwise)");
  CLI::Option* max_rate =
      watch->add_option("--max-rate", watch_options->max_rate_hz,
                        "live iteration events per second at most, the ones in between coalesced (default: the "
                        "daemon's, 10; 0 = every iteration)")
          ->check(CLI::Range(0.0, 1000.0));
  watch->callback([globals, watch_options, from, max_rate] {
    auto connection = globals->Connect();
    WatchToEnd(*connection, watch_options->id, from->count() ? watch_options->from : -1, globals->json,
               max_rate->count() ? std::optional<double>(watch_options->max_rate_hz) : std::nullopt);
  });
}

// `sltune checkpoints ID`: a session's checkpoints.
void AddCheckpointsCommand(CLI::App& app, const std::shared_ptr<GlobalOptions>& globals) {
  auto checkpoints_id = std::make_shared<std::string>();
  CLI::App* checkpoints = app.add_subcommand("checkpoints", "a session's checkpoints, oldest first");
  checkpoints->add_option("id", *checkpoints_id, "session id")->required();
  checkpoints->callback([globals, checkpoints_id] {
    auto connection = globals->Connect();
    auto context = connection->NewContext(kUnaryTimeoutS);
    v1::SessionRequest request;
    request.set_session_id(*checkpoints_id);
    v1::ListCheckpointsResponse response;
    connection->Check(connection->stub().ListCheckpoints(context.get(), request, &response),
                      "ListCheckpoints " + *checkpoints_id);
    if (globals->json) {
      PrintJson(response);
      return;
    }
    std::vector<std::vector<std::string>> rows = {{"CHECKPOINT", "ITERATION", "WRITTEN", "BYTES", "CHECKSUM"}};
    for (const v1::CheckpointInfo& c : response.checkpoints())
      rows.push_back({c.checkpoint_id(), std::to_string(c.iteration()), LocalTime(c.unix_ms()),
                      std::to_string(c.size_bytes()), c.checksum()});
    std::printf("%s", RenderTable(rows).c_str());
  });
}

}  // namespace

v1::Session CallSession(Connection& connection, const std::string& rpc, const std::string& id) {
  auto context = connection.NewContext(kUnaryTimeoutS);
  v1::SessionRequest request;
  request.set_session_id(id);
  v1::Session session;
  grpc::Status status;
  auto& stub = connection.stub();
  if (rpc == "GetSession") status = stub.GetSession(context.get(), request, &session);
  else if (rpc == "StartSession") status = stub.StartSession(context.get(), request, &session);
  else if (rpc == "PauseSession") status = stub.PauseSession(context.get(), request, &session);
  else if (rpc == "ResumeSession") status = stub.ResumeSession(context.get(), request, &session);
  else if (rpc == "StopSession") status = stub.StopSession(context.get(), request, &session);
  connection.Check(status, rpc + " " + id);
  return session;
}

void AddSessionCommands(CLI::App& app, const std::shared_ptr<GlobalOptions>& globals) {
  AddVersionCommand(app, globals);
  AddRigsCommand(app, globals);
  AddStartCommand(app, globals);
  AddSessionVerbCommands(app, globals);
  AddRmCommand(app, globals);
  AddLsCommand(app, globals);
  AddWatchCommand(app, globals);
  AddCheckpointsCommand(app, globals);
}

}  // namespace sltune::client
