// End to end: sltuned and sltune as processes. A session survives kill -9 of
// the daemon and resumes from its checkpoint; the CLI's commands work against
// a live daemon with the documented exit codes; TCP needs TLS and the token.
// Skipped (with the reason) when build/bin has no sltuned.
#include <signal.h>
#include <sys/stat.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <thread>
#include <tuple>

#include <gtest/gtest.h>

#include "sltune/client/formats.h"
#include "sltune/client/process.h"
#include "sltune/testing/cli_process.h"
#include "sltune/testing/daemon_process.h"
#include "sltune/testing/end_to_end_test.h"
#include "sltune/testing/files.h"
#include "sltune/testing/small_board.h"

namespace sltune::client {
namespace {

using testing::CliResult;
using testing::Daemon;
using testing::JsonOut;
using testing::ReadText;
using testing::RunSltune;
using json = nlohmann::json;

class DaemonEndToEndTest : public testing::EndToEndTest {
 protected:
  void SetUp() override {
    EndToEndTest::SetUp();
    if (IsSkipped()) return;
    rig_ = testing::WriteSceneFile(dir_.path() / "board.json");
  }

  CliResult Cli(const Daemon& daemon, std::vector<std::string> args, double timeout_s = 120) {
    args.insert(args.begin(), {"--server", daemon.socket_address()});
    return RunSltune(dir_.path(), args, timeout_s);
  }
  json Status(const Daemon& daemon, const std::string& id) {
    const CliResult result = Cli(daemon, {"status", id, "--json"});
    EXPECT_EQ(result.exit_code, 0) << result.err;
    return JsonOut(result);
  }
  // Starts a session and returns its id.
  std::string StartSession(const Daemon& daemon, std::vector<std::string> flags) {
    std::vector<std::string> args = {"--json", "start", "--rig", rig_, "--learning-rate", "0.005"};
    args.insert(args.end(), flags.begin(), flags.end());
    const CliResult result = Cli(daemon, args);
    EXPECT_EQ(result.exit_code, 0) << result.err;
    return JsonOut(result).value("id", std::string());
  }

  std::string rig_;
};

// What a `watch --json` output file holds so far.
struct WatchLog {
  int last_iteration = -1;   // of the last iteration event
  int last_checkpoint = -1;  // iteration of the last checkpoint event
  int events = 0;
};

WatchLog ReadWatchLog(const std::filesystem::path& path) {
  WatchLog log;
  std::istringstream lines(ReadText(path));
  std::string line;
  while (std::getline(lines, line)) {
    json event;
    try {
      event = json::parse(line);
    } catch (const json::exception&) {
      continue;  // a line being written
    }
    ++log.events;
    if (event.contains("iteration") && event["iteration"].is_object())
      log.last_iteration = event["iteration"].value("iteration", -1);
    if (event.contains("checkpoint") && event["checkpoint"].is_object())
      log.last_checkpoint = event["checkpoint"].value("iteration", -1);
  }
  return log;
}

TEST_F(DaemonEndToEndTest, SessionResumesFromItsCheckpointAfterKillNine) {
  constexpr int kIterations = 400, kCheckpointInterval = 20;
  Daemon daemon(dir_.path());
  std::string why;
  ASSERT_TRUE(daemon.Start(&why)) << why;
  const std::string id = StartSession(daemon, {"--name", "e2e", "--iterations", std::to_string(kIterations),
                                               "--checkpoint-interval", std::to_string(kCheckpointInterval),
                                               "--eval-interval", "100"});
  ASSERT_FALSE(id.empty());

  // Watch it (the CLI as a process) until it has passed a checkpoint and is
  // between two: the kill then loses the iterations since the checkpoint.
  // Every iteration (--max-rate 0): at the default 10 Hz a fast session can
  // pass the whole window between two events.
  const auto watch_out = dir_.path() / "watch.jsonl";
  auto watcher = Subprocess::Spawn({(testing::BinDir() / "sltune").string(), "--server", daemon.socket_address(),
                                    "--json", "watch", id, "--max-rate", "0"},
                                   watch_out, dir_.path() / "watch.err");
  WatchLog seen;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::minutes(3);
  for (;;) {
    seen = ReadWatchLog(watch_out);
    if (seen.last_checkpoint >= kCheckpointInterval && seen.last_iteration >= seen.last_checkpoint + 3 &&
        seen.last_iteration < seen.last_checkpoint + kCheckpointInterval - 3)
      break;
    ASSERT_LT(std::chrono::steady_clock::now(), deadline)
        << "no checkpoint seen; watch stderr: " << ReadText(dir_.path() / "watch.err");
    ASSERT_TRUE(watcher->Running()) << "watch ended early: " << ReadText(dir_.path() / "watch.err");
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ASSERT_LT(seen.last_iteration + 1, kIterations) << "the session finished before the kill: make it longer";

  EXPECT_EQ(daemon.Kill(SIGKILL), 128 + SIGKILL);
  // The watcher loses its server: exit code 2 (unreachable).
  const auto watch_exit = watcher->Wait(30);
  ASSERT_TRUE(watch_exit.has_value());
  EXPECT_EQ(*watch_exit, 2) << ReadText(dir_.path() / "watch.err");
  // Every event written before the kill; checkpoints may be newer than the last one seen.
  seen = ReadWatchLog(watch_out);
  const int checkpoint = seen.last_checkpoint;
  const int iterations_done_at_kill = seen.last_iteration + 1;

  ASSERT_TRUE(daemon.Start(&why)) << why;
  // Listed after the restart, resumed from its last checkpoint.
  const CliResult listed = Cli(daemon, {"ls", "--json"});
  ASSERT_EQ(listed.exit_code, 0) << listed.err;
  bool found = false;
  for (const json& session : JsonOut(listed).value("sessions", json::array())) found |= session.value("id", "") == id;
  EXPECT_TRUE(found) << listed.out;
  const json status = Status(daemon, id);
  const std::string state = status.value("state", "");
  EXPECT_TRUE(state == "SESSION_STATE_QUEUED" || state == "SESSION_STATE_RUNNING" ||
              state == "SESSION_STATE_INTERRUPTED" || state == "SESSION_STATE_FINISHED")
      << status.dump();
  EXPECT_GE(status.value("last_checkpoint_iteration", -1), checkpoint) << status.dump();
  EXPECT_GE(status.value("iteration", -1), checkpoint) << status.dump();
  // At most the iterations since the checkpoint are lost.
  EXPECT_GE(status.value("iteration", -1), iterations_done_at_kill - kCheckpointInterval) << status.dump();
  std::printf("killed at %d iterations done (last checkpoint seen: %d); after the restart: %s at %d, checkpoint %d\n",
              iterations_done_at_kill, checkpoint, state.c_str(), status.value("iteration", -1),
              status.value("last_checkpoint_iteration", -1));

  // It runs to the end: `watch` exits 0 with the session FINISHED.
  const CliResult watched = Cli(daemon, {"watch", id}, 600);
  EXPECT_EQ(watched.exit_code, 0) << watched.out << watched.err;
  const json finished = Status(daemon, id);
  EXPECT_EQ(finished.value("state", ""), "SESSION_STATE_FINISHED") << finished.dump();
  EXPECT_EQ(finished.value("iteration", -1), kIterations);

  // The recorded history says where it resumed: the first iteration after
  // the INTERRUPTED state is the checkpoint's, between the last checkpoint
  // seen and the kill, at most one checkpoint interval before the kill.
  const CliResult history = Cli(daemon, {"--json", "watch", id, "--from", "0"});
  ASSERT_EQ(history.exit_code, 0) << history.err;
  std::istringstream events(history.out);
  std::string line;
  bool interrupted = false;
  int resumed_at = -1;
  while (std::getline(events, line) && resumed_at < 0) {
    const json event = json::parse(line);
    if (event.contains("state") && event["state"].value("state", "") == "SESSION_STATE_INTERRUPTED") interrupted = true;
    if (interrupted && event.contains("iteration") && event["iteration"].is_object())
      resumed_at = event["iteration"].value("iteration", -1);
  }
  ASSERT_TRUE(interrupted) << "no INTERRUPTED state in the history";
  EXPECT_GE(resumed_at, checkpoint);
  EXPECT_LE(resumed_at, iterations_done_at_kill);
  EXPECT_LE(iterations_done_at_kill - resumed_at, kCheckpointInterval);
  EXPECT_EQ(resumed_at % kCheckpointInterval, 0) << "resumed between checkpoints";
  std::printf("resumed at iteration %d: %d iterations lost\n", resumed_at, iterations_done_at_kill - resumed_at);
  EXPECT_EQ(daemon.Kill(SIGTERM), 0) << ReadText(daemon.log());
}

// SIGTERM: the running session writes a checkpoint at the iteration it had
// reached and stops INTERRUPTED ("daemon shutdown"), the daemon exits 0, and
// the next start resumes the session from that checkpoint to the end. The
// checkpoint interval is longer than the session, so the only checkpoint
// there can be is the one the shutdown wrote.
TEST_F(DaemonEndToEndTest, SigtermCheckpointsTheRunningSessionWhichResumesAfterARestart) {
  constexpr int kIterations = 400;
  Daemon daemon(dir_.path());
  std::string why;
  ASSERT_TRUE(daemon.Start(&why)) << why;
  const std::string id = StartSession(daemon, {"--name", "sigterm", "--iterations", std::to_string(kIterations),
                                               "--checkpoint-interval", "100000", "--eval-interval", "0"});
  ASSERT_FALSE(id.empty());

  const auto watch_out = dir_.path() / "watch.jsonl";
  auto watcher = Subprocess::Spawn({(testing::BinDir() / "sltune").string(), "--server", daemon.socket_address(),
                                    "--json", "watch", id},
                                   watch_out, dir_.path() / "watch.err");
  WatchLog seen;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::minutes(3);
  while ((seen = ReadWatchLog(watch_out)).last_iteration < 5) {
    ASSERT_LT(std::chrono::steady_clock::now(), deadline) << "no iterations seen; watch stderr: "
                                                          << ReadText(dir_.path() / "watch.err");
    ASSERT_TRUE(watcher->Running()) << "watch ended early: " << ReadText(dir_.path() / "watch.err");
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ASSERT_LT(seen.last_iteration + 1, kIterations) << "the session finished before SIGTERM: make it longer";
  const int done_before_signal = seen.last_iteration + 1;

  // A clean shutdown exits 0 (the timeout only guards against a hang).
  EXPECT_EQ(daemon.Kill(SIGTERM, 60), 0) << ReadText(daemon.log());
  ASSERT_TRUE(watcher->Wait(30).has_value()) << "watch did not end with the daemon";
  seen = ReadWatchLog(watch_out);

  // What the daemon left on disk, read before any restart.
  const auto folder = dir_.path() / "state" / "sessions" / id;
  json status;
  try {
    status = json::parse(ReadText(folder / "status.json"));
  } catch (const json::exception& e) {
    FAIL() << "status.json: " << e.what();
  }
  EXPECT_EQ(status.value("state", ""), "SESSION_STATE_INTERRUPTED") << status.dump();
  EXPECT_EQ(status.value("state_reason", ""), "daemon shutdown") << status.dump();
  const int reached = status.value("iteration", -1);
  // No iteration lost: the checkpoint is at the iteration reached, which is
  // at least what the watcher saw before the signal (and every iteration the
  // watcher saw at all, since its stream ended after them).
  EXPECT_GE(reached, done_before_signal) << status.dump();
  EXPECT_GE(reached, seen.last_iteration + 1) << status.dump();
  EXPECT_LT(reached, kIterations) << status.dump();
  EXPECT_EQ(status.value("last_checkpoint_iteration", -2), reached) << status.dump();
  char checkpoint_name[32];
  std::snprintf(checkpoint_name, sizeof checkpoint_name, "c-%08d.ckpt", reached);
  EXPECT_TRUE(std::filesystem::exists(folder / "checkpoints" / checkpoint_name))
      << (folder / "checkpoints" / checkpoint_name).string();
  std::printf("SIGTERM after %d iterations seen: stopped at %d with checkpoint %s\n", done_before_signal, reached,
              checkpoint_name);

  // The restart resumes it from that checkpoint, and it finishes.
  ASSERT_TRUE(daemon.Start(&why)) << why;
  const json resumed = Status(daemon, id);
  const std::string state = resumed.value("state", "");
  EXPECT_TRUE(state == "SESSION_STATE_QUEUED" || state == "SESSION_STATE_RUNNING" || state == "SESSION_STATE_FINISHED")
      << resumed.dump();
  EXPECT_GE(resumed.value("iteration", -1), reached) << resumed.dump();
  const CliResult watched = Cli(daemon, {"watch", id}, 600);
  EXPECT_EQ(watched.exit_code, 0) << watched.out << watched.err;
  const json finished = Status(daemon, id);
  EXPECT_EQ(finished.value("state", ""), "SESSION_STATE_FINISHED") << finished.dump();
  EXPECT_EQ(finished.value("iteration", -1), kIterations);

  // The history: INTERRUPTED, then the first iteration run is the checkpoint's.
  const CliResult history = Cli(daemon, {"--json", "watch", id, "--from", "0"});
  ASSERT_EQ(history.exit_code, 0) << history.err;
  std::istringstream events(history.out);
  std::string line;
  bool interrupted = false;
  int resumed_at = -1;
  while (std::getline(events, line) && resumed_at < 0) {
    const json event = json::parse(line);
    if (event.contains("state") && event["state"].value("state", "") == "SESSION_STATE_INTERRUPTED") interrupted = true;
    if (interrupted && event.contains("iteration") && event["iteration"].is_object())
      resumed_at = event["iteration"].value("iteration", -1);
  }
  ASSERT_TRUE(interrupted) << "no INTERRUPTED state in the history";
  EXPECT_EQ(resumed_at, reached);
  EXPECT_EQ(daemon.Kill(SIGTERM), 0) << ReadText(daemon.log());
}

// Issue 15, section 4: the ready file is 0640 whatever the umask, and a name
// with a terminal escape is refused (the CLI prints what it gets escaped).
// Issue 15, section 2: SIGTERM ends whatever clients started within
// shutdown_timeout_s (2 s here) and a few seconds' backstop. Rig opens waiting
// for an agent that is down (rig_open_timeout_s at its maximum, the specs'
// connect_timeout a minute) end at once; an evaluation tuning a decoder for
// minutes, which nothing can interrupt, is left behind. sltuned exits 0 and
// every client hears that it stopped. The evaluation's rig is exclusive, so
// that its holder shows when the evaluation has begun.
TEST_F(DaemonEndToEndTest, SigtermEndsWithinTheShutdownTimeoutWhateverClientsStarted) {
  const auto config = dir_.path() / "sltuned.json";
  std::ofstream(config) << json{{"shutdown_timeout_s", 2}, {"rig_open_timeout_s", 3600}, {"exclusive_rigs", json::array({rig_})}}.dump();
  Daemon daemon(dir_.path(), {"--config", config.string()});
  std::string why;
  ASSERT_TRUE(daemon.Start(&why)) << why;
  const std::string sltune = (testing::BinDir() / "sltune").string();
  const std::string unreachable = "remote:127.0.0.1:1?insecure_loopback=1&connect_timeout=60";  // nothing listens
  std::vector<std::vector<std::string>> commands(3, {"rigs", unreachable});
  commands.push_back({"start", "--no-start", "--rig", unreachable});
  commands.push_back({"eval", "--rig", rig_, "--code", "hamiltonian", "-K", "4", "--decoder", "zncc-nn5",
                      "--tune-decoder", "100000"});
  std::vector<std::unique_ptr<Subprocess>> clients;
  for (std::size_t i = 0; i < commands.size(); ++i) {
    std::vector<std::string> argv = {sltune, "--server", daemon.socket_address()};
    argv.insert(argv.end(), commands[i].begin(), commands[i].end());
    clients.push_back(Subprocess::Spawn(argv, dir_.path() / ("client-" + std::to_string(i) + ".out"),
                                        dir_.path() / ("client-" + std::to_string(i) + ".err")));
  }
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::minutes(2);
  while (Cli(daemon, {"--json", "rigs", rig_}).out.find("evaluate-") == std::string::npos) {
    ASSERT_LT(std::chrono::steady_clock::now(), give_up) << "the evaluation never took its rig";
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  std::this_thread::sleep_for(std::chrono::seconds(1));  // the others reach the daemon too
  for (std::size_t i = 0; i < clients.size(); ++i)
    ASSERT_TRUE(clients[i]->Running()) << "client " << i << " ended early: "
                                       << ReadText(dir_.path() / ("client-" + std::to_string(i) + ".err"));

  const auto start = std::chrono::steady_clock::now();
  EXPECT_EQ(daemon.Kill(SIGTERM, 90), 0) << ReadText(daemon.log());
  const double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  EXPECT_LT(took, 2 + 3 + 10) << "the shutdown waited for the clients' work; log:\n" << ReadText(daemon.log());
  EXPECT_NE(ReadText(daemon.log()).find("exiting without them"), std::string::npos)
      << "the evaluation should have needed the backstop: " << ReadText(daemon.log());
  for (std::size_t i = 0; i < clients.size(); ++i) {
    const auto exit_code = clients[i]->Wait(30);
    ASSERT_TRUE(exit_code.has_value()) << "client " << i << " still runs";
    EXPECT_NE(*exit_code, 0);
    const std::string err = ReadText(dir_.path() / ("client-" + std::to_string(i) + ".err"));
    EXPECT_TRUE(err.find("UNAVAILABLE") != std::string::npos || err.find("CANCELLED") != std::string::npos)
        << "client " << i << ": " << err;
  }
}

// Issue 27, item 8: a second SIGTERM or SIGINT while the shutdown is in
// progress exits at once with status 1 (docs/daemon.md), not by the signal
// (143 or 130). An evaluation that computes for minutes holds the shutdown
// for its shutdown_timeout_s of 30 s, so the second signal, 0.5 s or 2 s
// after the first, finds it still going; a session runs too.
TEST_F(DaemonEndToEndTest, ASecondSignalDuringTheShutdownExitsWithStatusOne) {
  const std::string sltune = (testing::BinDir() / "sltune").string();
  int run = 0;
  for (const auto& [first, second, delay_s] :
       {std::tuple{SIGTERM, SIGTERM, 0.5}, std::tuple{SIGINT, SIGINT, 2.0},
        std::tuple{SIGTERM, SIGINT, 1.0}}) {
    SCOPED_TRACE(std::string(strsignal(first)) + ", then " + strsignal(second) + " " +
                 std::to_string(delay_s) + " s later");
    // A folder of its own per run: the killed daemon's session is not resumed by the next.
    const auto folder = dir_.path() / ("run-" + std::to_string(++run));
    std::filesystem::create_directories(folder);
    rig_ = testing::WriteSceneFile(folder / "board.json");
    testing::WriteSceneFile(folder / "session.json");
    const auto config = folder / "sltuned.json";
    std::ofstream(config)
        << json{{"shutdown_timeout_s", 30}, {"exclusive_rigs", json::array({rig_})}}.dump();
    Daemon daemon(folder, {"--config", config.string()});
    std::string why;
    ASSERT_TRUE(daemon.Start(&why)) << why;
    const CliResult session =
        Cli(daemon, {"--json", "start", "--rig", "sim:" + (folder / "session.json").string(),
                     "--iterations", "100000", "--checkpoint-interval", "100000"});
    ASSERT_EQ(session.exit_code, 0)
        << session.err;  // on a rig of its own: the evaluation holds the other
    auto evaluation = Subprocess::Spawn(
        {sltune, "--server", daemon.socket_address(), "eval", "--rig", rig_, "--code",
         "hamiltonian", "-K", "4", "--decoder", "zncc-nn5", "--tune-decoder", "100000"},
        folder / "eval.out", folder / "eval.err");
    const auto give_up = std::chrono::steady_clock::now() + std::chrono::minutes(2);
    while (Cli(daemon, {"--json", "rigs", rig_}).out.find("evaluate-") == std::string::npos) {
      ASSERT_LT(std::chrono::steady_clock::now(), give_up) << "the evaluation never took its rig";
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    daemon.Signal(first);
    std::this_thread::sleep_for(std::chrono::duration<double>(delay_s));
    ASSERT_FALSE(daemon.Wait(0).has_value())
        << "the shutdown ended before the second signal: " << ReadText(daemon.log());
    const auto sent = std::chrono::steady_clock::now();
    daemon.Signal(second);
    const auto status = daemon.Wait(10);
    ASSERT_TRUE(status.has_value()) << "still running 10 s after the second signal";
    EXPECT_EQ(*status, 1) << "128 + " << *status - 128 << " is death by a signal; log:\n"
                          << ReadText(daemon.log());
    EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - sent).count(), 5)
        << "not at once";
    EXPECT_NE(ReadText(daemon.log()).find("again: exiting without waiting"), std::string::npos)
        << ReadText(daemon.log());
    evaluation->Wait(30);
  }
}

TEST_F(DaemonEndToEndTest, ReadyFileIsPrivateAndControlCharactersInNamesAreRefused) {
  Daemon daemon(dir_.path());
  std::string why;
  const mode_t old_umask = ::umask(0);
  const bool started = daemon.Start(&why);
  ::umask(old_umask);
  ASSERT_TRUE(started) << why;
  struct stat ready {};
  ASSERT_EQ(::stat((dir_.path() / "ready.json").c_str(), &ready), 0);
  EXPECT_EQ(ready.st_mode & 0777, 0640u);

  const CliResult refused = Cli(daemon, {"start", "--no-start", "--rig", rig_, "--name", "\x1b]0;pwned\x07"});
  EXPECT_NE(refused.exit_code, 0);
  EXPECT_NE(refused.err.find("name: control characters"), std::string::npos) << refused.err;
  EXPECT_EQ(refused.err.find('\x1b'), std::string::npos) << "the CLI echoed an escape raw";
}

TEST_F(DaemonEndToEndTest, CommandsAndExitCodes) {
  Daemon daemon(dir_.path());
  std::string why;
  ASSERT_TRUE(daemon.Start(&why)) << why;

  // version, rigs
  EXPECT_EQ(Cli(daemon, {"version"}).exit_code, 0);
  const CliResult rigs = Cli(daemon, {"--json", "rigs"});
  ASSERT_EQ(rigs.exit_code, 0) << rigs.err;
  EXPECT_NE(rigs.out.find("sim:board"), std::string::npos) << rigs.out;
  EXPECT_EQ(Cli(daemon, {"rigs", rig_}).exit_code, 0);
  // The cameras of the daemon's host: a table (possibly empty) after the rigs; never with a SPEC.
  const CliResult discovered = Cli(daemon, {"rigs", "--discover"}, 60);
  ASSERT_EQ(discovered.exit_code, 0) << discovered.err;
  EXPECT_NE(discovered.out.find("sim:board"), std::string::npos) << discovered.out;
  EXPECT_TRUE(discovered.out.find("CAMERA") != std::string::npos ||
              discovered.out.find("no camera found") != std::string::npos)
      << discovered.out;
  EXPECT_NE(Cli(daemon, {"rigs", "--discover", rig_}).exit_code, 0);

  // A short session, to the end with --wait.
  const CliResult waited = Cli(daemon, {"start", "--rig", rig_, "--iterations", "30", "--checkpoint-interval", "10",
                                        "--eval-interval", "10", "--learning-rate", "0.005", "--wait"},
                               300);
  ASSERT_EQ(waited.exit_code, 0) << waited.out << waited.err;
  const CliResult listed = Cli(daemon, {"--json", "ls", "--state", "finished"});
  ASSERT_EQ(listed.exit_code, 0);
  const json sessions = JsonOut(listed).value("sessions", json::array());
  ASSERT_EQ(sessions.size(), 1u) << listed.out;
  const std::string id = sessions[0].value("id", "");
  EXPECT_EQ(Status(daemon, id).value("iteration", -1), 30);
  EXPECT_EQ(Cli(daemon, {"status", id}).exit_code, 0);
  EXPECT_EQ(Cli(daemon, {"checkpoints", id}).exit_code, 0);

  // Results in every format.
  const auto out = dir_.path();
  ASSERT_EQ(Cli(daemon, {"patterns", "get", id, "--format", "npy", "-o", (out / "p.npy").string()}).exit_code, 0);
  const NpyFloat32 npy = DecodeNpyFloat32(ReadFile(out / "p.npy"));
  EXPECT_EQ(npy.shape, (std::vector<std::size_t>{4, 256}));
  ASSERT_EQ(Cli(daemon, {"patterns", "get", id, "-o", (out / "p.json").string()}).exit_code, 0);
  const v1::PatternSet from_json = PatternsFromJson(ReadFile(out / "p.json"));
  ASSERT_EQ(from_json.values_size(), 4 * 256);
  for (int i = 0; i < from_json.values_size(); ++i) ASSERT_EQ(from_json.values(i), npy.values[static_cast<std::size_t>(i)]);
  EXPECT_EQ(from_json.session_id(), id);
  const CliResult csv = Cli(daemon, {"patterns", "get", id, "--format", "csv"});
  ASSERT_EQ(csv.exit_code, 0);
  EXPECT_EQ(PatternsFromCsv(csv.out).values_size(), 4 * 256);
  ASSERT_EQ(Cli(daemon, {"patterns", "get", id, "-o", (out / "p.png").string()}).exit_code, 0);
  const Image16 bands = DecodePng16(ReadFile(out / "p.png"));
  EXPECT_EQ(bands.height, 4 * 64);
  EXPECT_EQ(bands.width, 256);
  const CliResult decoder = Cli(daemon, {"decoder", "get", id, "-o", (out / "decoder.json").string()});
  ASSERT_EQ(decoder.exit_code, 0) << decoder.err;
  EXPECT_EQ(json::parse(ReadFile(out / "decoder.json")).value("kind", ""), "zncc-nn5");
  const CliResult plot = Cli(daemon, {"plot", id, "-o", (out / "plot").string()});
  ASSERT_EQ(plot.exit_code, 0) << plot.err;
  for (const char* file : {"loss.png", "patterns.png", "spectra.png", "patterns_bands.png"})
    EXPECT_TRUE(std::filesystem::exists(out / "plot" / file)) << file;

  // Evaluation: the session's patterns and decoder, a code with maps, a pattern file.
  const CliResult eval = Cli(daemon, {"--json", "eval", "--rig", rig_, "--session", id}, 300);
  ASSERT_EQ(eval.exit_code, 0) << eval.err;
  // int64 fields are strings in the proto3 JSON mapping.
  EXPECT_GT(std::stoll(JsonOut(eval)["metrics"].value("valid_pixels", "0")), 0) << eval.out;
  const CliResult maps = Cli(daemon, {"eval", "--rig", rig_, "--code", "mps16", "--maps", (out / "maps").string()}, 300);
  ASSERT_EQ(maps.exit_code, 0) << maps.err;
  EXPECT_TRUE(std::filesystem::exists(out / "maps" / "error.png"));
  EXPECT_EQ(DecodeNpyFloat32(ReadFile(out / "maps" / "disparity.npy")).shape, (std::vector<std::size_t>{120, 160}));
  EXPECT_EQ(Cli(daemon, {"eval", "--rig", rig_, "--patterns", (out / "p.json").string(), "--decoder",
                         (out / "decoder.json").string()}, 300)
                .exit_code,
            0);

  // Decoding uploaded images: images that show the patterns themselves
  // (pixel x shows column x) decode to about column x.
  std::vector<std::string> decode_args = {"decode", "--patterns", (out / "p.json").string(), "--decoder", "zncc",
                                          "-o", (out / "decoded").string()};
  for (int k = 0; k < 4; ++k) {
    std::vector<std::uint8_t> pixels(8 * 256);
    for (int y = 0; y < 8; ++y)
      for (int x = 0; x < 256; ++x)
        pixels[static_cast<std::size_t>(y * 256 + x)] =
            static_cast<std::uint8_t>(std::lround(255.0f * from_json.values(k * 256 + x)));
    const auto path = out / ("frame" + std::to_string(k) + ".png");
    WriteFile(path, EncodePng8(256, 8, pixels));
    decode_args.push_back(path.string());
  }
  const CliResult decoded = Cli(daemon, decode_args, 300);
  ASSERT_EQ(decoded.exit_code, 0) << decoded.err;
  const NpyFloat32 columns = DecodeNpyFloat32(ReadFile(out / "decoded" / "correspondence.npy"));
  ASSERT_EQ(columns.shape, (std::vector<std::size_t>{8, 256}));
  int near = 0;
  for (int x = 0; x < 256; ++x) near += std::abs(columns.values[static_cast<std::size_t>(3 * 256 + x)] - x) <= 1;
  EXPECT_GT(near, 128) << "most pixels should decode to their own column";

  // Lifecycle: pause, resume, stop, start again, stop, rm.
  const std::string long_id = StartSession(daemon, {"--iterations", "100000", "--checkpoint-interval", "5"});
  ASSERT_FALSE(long_id.empty());
  const CliResult paused = Cli(daemon, {"--json", "pause", long_id});
  EXPECT_EQ(paused.exit_code, 0) << paused.err;
  EXPECT_EQ(JsonOut(paused).value("state", ""), "SESSION_STATE_PAUSED");
  EXPECT_EQ(Cli(daemon, {"pause", long_id}).exit_code, 4);  // FAILED_PRECONDITION: already paused
  EXPECT_EQ(JsonOut(Cli(daemon, {"--json", "resume", long_id})).value("state", ""), "SESSION_STATE_RUNNING");
  EXPECT_EQ(Cli(daemon, {"rm", long_id}).exit_code, 4);  // still running
  EXPECT_EQ(JsonOut(Cli(daemon, {"--json", "stop", long_id})).value("state", ""), "SESSION_STATE_STOPPED");
  EXPECT_EQ(Cli(daemon, {"watch", long_id}).exit_code, 6);  // a stopped session's outcome
  const CliResult restarted = Cli(daemon, {"--json", "start", long_id});
  EXPECT_EQ(restarted.exit_code, 0) << restarted.err;
  EXPECT_EQ(JsonOut(Cli(daemon, {"--json", "stop", long_id})).value("state", ""), "SESSION_STATE_STOPPED");
  EXPECT_EQ(Cli(daemon, {"rm", long_id}).exit_code, 0);
  EXPECT_EQ(Cli(daemon, {"status", long_id}).exit_code, 3);

  // Not found, invalid argument (named by the daemon).
  EXPECT_EQ(Cli(daemon, {"status", "s-no-such-session"}).exit_code, 3);
  EXPECT_EQ(Cli(daemon, {"patterns", "get", id, "--checkpoint", "c-99999999"}).exit_code, 3);
  const CliResult invalid = Cli(daemon, {"start", "--rig", rig_, "--iterations", "-5"});
  EXPECT_EQ(invalid.exit_code, 4) << invalid.err;
  EXPECT_NE(invalid.err.find("iterations"), std::string::npos) << invalid.err;
  const CliResult unknown_rig = Cli(daemon, {"start", "--rig", "sim:no-such-preset"});
  EXPECT_EQ(unknown_rig.exit_code, 3) << unknown_rig.err;  // an unknown rig (docs/cli.md's table)
  std::ofstream(out / "bad-spec.json") << R"({"num_patterns": 4, "learning_rat": 0.1})";
  const CliResult bad_spec = Cli(daemon, {"start", "--rig", rig_, "--spec", (out / "bad-spec.json").string()});
  EXPECT_EQ(bad_spec.exit_code, 4);
  EXPECT_NE(bad_spec.err.find("learning_rat"), std::string::npos) << bad_spec.err;
  EXPECT_EQ(daemon.Kill(SIGTERM), 0) << ReadText(daemon.log());
}

TEST_F(DaemonEndToEndTest, DemoStartsAPrivateDaemonWhenNoneAnswers) {
  const auto out = dir_.path() / "demo-out";
  // Nothing listens on this socket, so the demo starts its own sltuned.
  const CliResult demo = RunSltune(dir_.path(),
                                   {"--server", "unix:" + (dir_.path() / "nobody.sock").string(), "demo", "--quick",
                                    "--iterations", "20", "--train-rig", rig_, "--test-rig", rig_, "-o", out.string()},
                                   600);
  ASSERT_EQ(demo.exit_code, 0) << demo.out << demo.err;
  EXPECT_NE(demo.out.find("starting a private one"), std::string::npos) << demo.out;
  EXPECT_NE(demo.out.find("| auto-tuned (0-tol) | zncc-nn5 (tuned) |"), std::string::npos) << demo.out;
  EXPECT_NE(demo.out.find("| MPS16 "), std::string::npos) << demo.out;
  for (const char* file : {"loss.png", "patterns.png", "spectra.png", "patterns.json", "decoder.json",
                           "maps/tuned_zncc-nn5_error.png", "maps/mps16_zncc5_disparity.npy"})
    EXPECT_TRUE(std::filesystem::exists(out / file)) << file;
  EXPECT_EQ(PatternsFromJson(ReadFile(out / "patterns.json")).num_patterns(), 4);
}

// Issue 15, section 5: told to stop, `sltune demo` stops its private daemon
// and removes what it made, for each of SIGINT, SIGTERM and SIGHUP.
TEST_F(DaemonEndToEndTest, DemoCleansUpItsPrivateDaemonOnEachTerminationSignal) {
  for (const int signal_number : {SIGINT, SIGTERM, SIGHUP}) {
    SCOPED_TRACE(strsignal(signal_number));
    const std::filesystem::path tmp = dir_.path() / ("tmp-" + std::to_string(signal_number));
    std::filesystem::create_directories(tmp);
    // The private daemon's folder lands in $TMPDIR.
    const char* old_tmpdir = std::getenv("TMPDIR");
    const std::string saved = old_tmpdir ? old_tmpdir : "";
    ::setenv("TMPDIR", tmp.c_str(), 1);
    auto client = Subprocess::Spawn({(testing::BinDir() / "sltune").string(), "--server",
                                     "unix:" + (dir_.path() / "nobody.sock").string(), "demo", "--iterations", "100000",
                                     "--decoder-iterations", "0", "--train-rig", rig_, "--test-rig", rig_, "-o",
                                     (tmp / "out").string()},
                                    tmp / "client.out", tmp / "client.err");
    if (old_tmpdir) ::setenv("TMPDIR", saved.c_str(), 1); else ::unsetenv("TMPDIR");
    // Wait until the private daemon is up and tuning.
    std::filesystem::path daemon_dir;
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
    while (std::chrono::steady_clock::now() < deadline && daemon_dir.empty()) {
      for (const auto& entry : std::filesystem::directory_iterator(tmp))
        if (entry.path().filename().string().rfind("sltune-demo-", 0) == 0 && std::filesystem::exists(entry.path() / "ready.json"))
          daemon_dir = entry.path();
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    ASSERT_FALSE(daemon_dir.empty()) << ReadText(tmp / "client.out") << ReadText(tmp / "client.err");
    const json ready = json::parse(ReadText(daemon_dir / "ready.json"));
    const pid_t daemon_pid = ready.at("pid").get<pid_t>();
    std::this_thread::sleep_for(std::chrono::milliseconds(500));  // a session running
    client->Signal(signal_number);
    const auto status = client->Wait(60);
    ASSERT_TRUE(status.has_value()) << "the client did not stop";
    EXPECT_EQ(*status, 128 + signal_number) << "it ends as the signal says";
    EXPECT_FALSE(std::filesystem::exists(daemon_dir)) << "the private daemon's folder is left: " << daemon_dir;
    // The daemon is gone (reaped by the client, so not even a zombie).
    EXPECT_NE(::kill(daemon_pid, 0), 0) << "the private daemon (pid " << daemon_pid << ") still runs";
  }
}

TEST_F(DaemonEndToEndTest, TcpNeedsTheBearerToken) {
  if (std::system("command -v openssl > /dev/null 2>&1") != 0) GTEST_SKIP() << "openssl is not installed";
  const auto dir = dir_.path();
  const std::string make_cert = "openssl req -x509 -newkey rsa:2048 -nodes -days 1 -subj /CN=localhost "
                                "-addext subjectAltName=DNS:localhost,IP:127.0.0.1 -keyout " +
                                (dir / "key.pem").string() + " -out " + (dir / "cert.pem").string() +
                                " > /dev/null 2>&1";
  ASSERT_EQ(std::system(make_cert.c_str()), 0) << make_cert;
  auto write_secret = [](const std::filesystem::path& path, const std::string& text) {
    std::ofstream(path) << text << "\n";
    ::chmod(path.c_str(), 0600);
  };
  write_secret(dir / "token", "e2e-token-0123456789abcdef");
  write_secret(dir / "wrong-token", "e2e-token-not-the-right-one");
  Daemon daemon(dir, {"--tcp", "127.0.0.1:0", "--tls-cert", (dir / "cert.pem").string(), "--tls-key",
                      (dir / "key.pem").string(), "--token-file", (dir / "token").string()});
  std::string why;
  ASSERT_TRUE(daemon.Start(&why)) << why;
  std::string tcp;
  for (const std::string& address : daemon.addresses())
    if (address.rfind("unix:", 0) != 0) tcp = address;
  ASSERT_FALSE(tcp.empty()) << "no TCP address in the ready file: " << ReadText(dir / "ready.json") << " "
                            << daemon.addresses().size();
  const std::vector<std::string> tls = {"--server", tcp, "--tls-ca", (dir / "cert.pem").string(),
                                        "--tls-server-name", "localhost"};
  auto run = [&](std::vector<std::string> extra) {
    std::vector<std::string> args = tls;
    args.insert(args.end(), extra.begin(), extra.end());
    return RunSltune(dir, args);
  };
  const CliResult no_token = run({"ls"});
  EXPECT_EQ(no_token.exit_code, 7) << no_token.err;
  EXPECT_NE(no_token.err.find("UNAUTHENTICATED"), std::string::npos) << no_token.err;
  EXPECT_EQ(run({"--token-file", (dir / "wrong-token").string(), "ls"}).exit_code, 7);
  const CliResult with_token = run({"--token-file", (dir / "token").string(), "ls"});
  EXPECT_EQ(with_token.exit_code, 0) << with_token.err;
  // The unix socket needs no token.
  EXPECT_EQ(RunSltune(dir, {"--server", daemon.socket_address(), "ls"}).exit_code, 0);
  EXPECT_EQ(daemon.Kill(SIGTERM), 0) << ReadText(daemon.log());
}

}  // namespace
}  // namespace sltune::client
