// Do watchers slow the job? (issue 5: 50 concurrent watchers must leave the
// iteration rate within 10% of the unwatched rate.)
//
// One daemon in this process: the real SessionManager on a temporary state
// directory and the Tuner server on a temporary unix socket. The same session
// spec runs alternately unwatched and with W WatchSession streams (W - S
// reading as fast as they can, S slow readers that sleep between events and so
// exercise coalescing), R times each, in each of these variants:
//
//   fast/in-process     K = 2, ZNCC, 5% minibatch: short iterations, the
//                       hardest case for event fan-out; the watch clients are
//                       threads of this process, competing with the job for
//                       the same cores (the worst case: a real CLI runs
//                       elsewhere or at least in its own process).
//   fast/child          the same spec; the watch clients run in a child
//                       process (this program with --client), at the nice
//                       level given (--child-nice, default 0: plain sharing).
//   default/in-process  the default tuning spec (K = 4, ZNCC-NN_5, Jacobian
//                       every 15, ground truth every 50 iterations): what a
//                       session really runs.
//   default/child
//
// The rate is measured by the job itself: the iteration events' timestamps
// from the session's recorded history (after a warm-up), so nothing observes
// the unwatched runs. Every watcher must receive the final FINISHED state
// event (and every stream end OK); the bench fails (exit 1) otherwise. CPU
// is reported split into the daemon (job + server) and the watch clients, and
// the daemon's extra CPU per event delivered to one watcher is the server-side
// fan-out cost. Prints JSON with every repeat, medians and ratios (target >= 0.90).
// The watchers ask for what `sltune watch` asks for: the daemon's default
// iteration rate (10 Hz), unless --watch-rate HZ says otherwise (0: every
// iteration, the most a watcher can cost). Every watcher must also account for
// every iteration (sent, or counted in a later event's `coalesced`).
//
//   sltune_watchers_bench [--repeats R] [--iterations I] [--default-iterations J]
//                         [--watchers W] [--slow S] [--variants LIST] [--child-nice N]
//                         [--watch-rate HZ]
//   LIST: comma-separated of fast/in-process, fast/child, default/in-process, default/child (default: all)
#include <signal.h>
#include <spawn.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <grpcpp/grpcpp.h>
#include <nlohmann/json.hpp>
#include <spdlog/sinks/stdout_sinks.h>
#include <spdlog/spdlog.h>

#include "event_queue.h"
#include "sltune/server/session_manager.h"
#include "sltune/v1/tuner.grpc.pb.h"
#include "tuner_server.h"
#include "sltune/core/float_environment.h"

extern char** environ;

namespace {

using sltune::server::SessionManager;
namespace v1 = sltune::v1;
using json = nlohmann::json;

struct Settings {
  int repeats = 3;
  int iterations = 150;         // fast spec
  int default_iterations = 60;  // default spec: its iterations take several times longer
  int warmup = 5;  // iterations left out of the rate: rig set-up, first Jacobian and ground truth
  int watchers = 50;
  int slow = 5;
  int slow_delay_ms = 250;  // several iterations per event: these readers fall behind and coalesce
  int child_nice = 0;
  double watch_rate_hz = -1;  // < 0: unset, the daemon's default
  std::vector<std::string> variants = {"fast/in-process", "fast/child", "default/in-process", "default/child"};
};

v1::TuningSpec BenchSpec(const std::string& kind, const Settings& settings) {
  v1::TuningSpec spec;
  if (kind == "fast") {
    // The shorter an iteration, the larger the share of event fan-out in it.
    spec.set_num_patterns(2);
    spec.set_decoder("zncc");
    spec.set_iterations(settings.iterations);
    spec.set_minibatch_fraction(0.05);
    spec.set_jacobian_interval(1000000);
    spec.set_ground_truth_interval(1000000);
    spec.set_eval_interval(0);
  } else {
    spec.set_iterations(settings.default_iterations);  // everything else: the daemon's defaults
  }
  return spec;
}

double CpuSeconds(const rusage& usage) {
  return static_cast<double>(usage.ru_utime.tv_sec + usage.ru_stime.tv_sec) +
         1e-6 * static_cast<double>(usage.ru_utime.tv_usec + usage.ru_stime.tv_usec);
}

// The whole process's CPU time.
double ProcessCpuSeconds() {
  rusage usage{};
  ::getrusage(RUSAGE_SELF, &usage);
  return CpuSeconds(usage);
}

double ThreadCpuSeconds() {
  timespec now{};
  ::clock_gettime(CLOCK_THREAD_CPUTIME_ID, &now);
  return static_cast<double>(now.tv_sec) + 1e-9 * static_cast<double>(now.tv_nsec);
}

// The 1-minute load average: the machine is shared, so the report says how busy it was.
double LoadAverage() {
  std::ifstream in("/proc/loadavg");
  double load = 0;
  in >> load;
  return load;
}

double Median(std::vector<double> values) {
  std::sort(values.begin(), values.end());
  const std::size_t n = values.size();
  if (n == 0) return 0;
  return n % 2 == 1 ? values[n / 2] : 0.5 * (values[n / 2 - 1] + values[n / 2]);
}

// What the watch clients saw, summed over them.
struct WatchTally {
  std::atomic<long long> fast_events{0};
  std::atomic<long long> min_fast_events{-1};
  std::atomic<long long> slow_events{0};
  std::atomic<long long> slow_coalesced{0};
  std::atomic<int> final_state{0};  // watchers whose last event was the FINISHED state
  std::atomic<long long> min_iterations_represented{-1};  // over watchers: iterations sent + coalesced
  std::atomic<int> not_ok{0};
  std::atomic<double> cpu_s{0};     // the client threads' own CPU time

  json ToJson() const {
    return {{"fast_events", fast_events.load()},  {"min_fast_events", min_fast_events.load()},
            {"slow_events", slow_events.load()},  {"slow_coalesced", slow_coalesced.load()},
            {"final_state", final_state.load()},  {"not_ok", not_ok.load()},
            {"min_iterations_represented", min_iterations_represented.load()},
            {"cpu_s", cpu_s.load()}};
  }
};

// Reads one watch stream to its end (sleeping `delay_ms` after each event).
void Watch(const std::string& address, const std::string& session_id, int delay_ms, double rate_hz,
           std::atomic<int>* opened, WatchTally* tally) {
  const double cpu_start = ThreadCpuSeconds();
  // Its own connection, as each CLI would have.
  grpc::ChannelArguments arguments;
  arguments.SetInt("grpc.use_local_subchannel_pool", 1);
  auto channel = grpc::CreateCustomChannel(address, grpc::InsecureChannelCredentials(), arguments);
  auto stub = v1::Tuner::NewStub(channel);
  grpc::ClientContext context;
  v1::WatchSessionRequest request;
  request.set_session_id(session_id);
  request.set_from_iteration(-1);
  if (delay_ms > 0) request.set_max_queue(4);  // a small bound: this reader will lag
  if (rate_hz >= 0) request.set_max_iteration_rate_hz(rate_hz);
  auto reader = stub->WatchSession(&context, request);
  reader->WaitForInitialMetadata();
  ++*opened;
  long long events = 0, coalesced = 0, represented = 0;
  bool last_is_finished = false;
  v1::SessionEvent event;
  while (reader->Read(&event)) {
    ++events;
    coalesced += event.coalesced();
    if (event.has_iteration()) represented += 1 + event.coalesced();
    last_is_finished = event.has_state() && event.state().state() == v1::SESSION_STATE_FINISHED;
    if (delay_ms > 0) std::this_thread::sleep_for(std::chrono::milliseconds(delay_ms));
  }
  if (!reader->Finish().ok()) ++tally->not_ok;
  if (last_is_finished) ++tally->final_state;
  long long fewest = tally->min_iterations_represented.load();
  while ((fewest < 0 || represented < fewest) &&
         !tally->min_iterations_represented.compare_exchange_weak(fewest, represented)) {
  }
  if (delay_ms > 0) {
    tally->slow_events += events;
    tally->slow_coalesced += coalesced;
  } else {
    tally->fast_events += events;
    long long seen = tally->min_fast_events.load();
    while ((seen < 0 || events < seen) && !tally->min_fast_events.compare_exchange_weak(seen, events)) {
    }
  }
  double total = tally->cpu_s.load();
  const double mine = ThreadCpuSeconds() - cpu_start;
  while (!tally->cpu_s.compare_exchange_weak(total, total + mine)) {
  }
}

// The watch clients of one run: W threads, S of them slow.
class Watchers {
 public:
  Watchers(const std::string& address, const std::string& id, const Settings& settings) {
    const int slow = std::min(settings.slow, settings.watchers);
    for (int w = 0; w < settings.watchers; ++w)
      threads_.emplace_back(Watch, address, id, w < slow ? settings.slow_delay_ms : 0, settings.watch_rate_hz, &opened_,
                            &tally_);
  }
  void WaitOpened(int watchers) {
    while (opened_.load() < watchers) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  const WatchTally& Join() {
    for (auto& thread : threads_) thread.join();
    threads_.clear();
    return tally_;
  }

 private:
  std::atomic<int> opened_{0};
  WatchTally tally_;
  std::vector<std::thread> threads_;
};

// --client ADDRESS SESSION W S DELAY_MS NICE RATE: the watch clients as a child
// process. Prints "ready" once every stream is open, then a JSON line with
// the tally and the process's CPU time.
int ClientMain(char** argv) {
  Settings settings;
  const std::string address = argv[0], id = argv[1];
  settings.watchers = std::atoi(argv[2]);
  settings.slow = std::atoi(argv[3]);
  settings.slow_delay_ms = std::atoi(argv[4]);
  const int nice_level = std::atoi(argv[5]);
  settings.watch_rate_hz = std::atof(argv[6]);
  // Before any thread exists, so that all of them (gRPC's too) inherit it.
  if (nice_level != 0 && ::setpriority(PRIO_PROCESS, 0, nice_level) != 0) std::perror("setpriority");
  Watchers watchers(address, id, settings);
  watchers.WaitOpened(settings.watchers);
  std::cout << "ready" << std::endl;
  json tally = watchers.Join().ToJson();
  tally["process_cpu_s"] = ProcessCpuSeconds();
  std::cout << tally.dump() << std::endl;
  return 0;
}

// The child's side as the parent sees it.
class ChildWatchers {
 public:
  ChildWatchers(const std::string& address, const std::string& id, const Settings& settings) {
    int pipe_fds[2];
    if (::pipe(pipe_fds) != 0) std::exit(1);
    const std::vector<std::string> args = {"sltune_watchers_bench", "--client", address, id,
                                           std::to_string(settings.watchers), std::to_string(settings.slow),
                                           std::to_string(settings.slow_delay_ms), std::to_string(settings.child_nice),
                                           std::to_string(settings.watch_rate_hz)};
    std::vector<char*> argv;
    for (const auto& arg : args) argv.push_back(const_cast<char*>(arg.c_str()));
    argv.push_back(nullptr);
    // posix_spawn, not fork: this process has gRPC's threads running.
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_adddup2(&actions, pipe_fds[1], STDOUT_FILENO);
    posix_spawn_file_actions_addclose(&actions, pipe_fds[0]);
    posix_spawn_file_actions_addclose(&actions, pipe_fds[1]);
    const int spawned = ::posix_spawn(&pid_, "/proc/self/exe", &actions, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&actions);
    ::close(pipe_fds[1]);
    if (spawned != 0) {
      std::cerr << "posix_spawn: " << std::strerror(spawned) << "\n";
      std::exit(1);
    }
    out_ = ::fdopen(pipe_fds[0], "r");
  }
  ~ChildWatchers() {
    if (out_) std::fclose(out_);
    if (pid_ > 0) ::waitpid(pid_, nullptr, 0);
  }
  bool WaitOpened() { return ReadLine() == "ready"; }
  // The child's report, once it has exited.
  json Join() {
    std::string last, line;
    while (!(line = ReadLine()).empty()) last = line;
    int status = 0;
    ::waitpid(pid_, &status, 0);
    pid_ = -1;
    if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) return json::object();
    return json::parse(last, nullptr, /*allow_exceptions=*/false);
  }

 private:
  std::string ReadLine() {
    std::string line;
    for (int c; (c = std::fgetc(out_)) != EOF && c != '\n';) line += static_cast<char>(c);
    return line;
  }
  pid_t pid_ = -1;
  std::FILE* out_ = nullptr;
};

// Iterations per second between the warm-up and the last iteration, from the
// job's own event timestamps.
double RateFromHistory(SessionManager& manager, const std::string& id, int warmup) {
  v1::WatchSessionRequest request;
  request.set_session_id(id);
  request.set_from_iteration(0);
  request.set_max_queue(65536);
  auto queue = manager.Watch(request);
  if (!queue.ok()) return 0;
  long long first_ms = -1, last_ms = -1;
  int first = -1, last = -1;
  v1::SessionEvent event;
  while ((*queue)->TryPop(&event)) {
    if (!event.has_iteration() || event.iteration().iteration() < warmup) continue;
    if (first < 0) {
      first = event.iteration().iteration();
      first_ms = event.unix_ms();
    }
    last = event.iteration().iteration();
    last_ms = event.unix_ms();
  }
  (*queue)->Cancel();
  if (last <= first || last_ms <= first_ms) return 0;
  return (last - first) * 1000.0 / static_cast<double>(last_ms - first_ms);
}

struct RunResult {
  double iterations_per_s = 0;
  double process_cpu_s = 0;  // this process: the daemon, plus the clients when in-process
  double client_cpu_s = 0;   // the watch clients (threads here, or the child process)
  double daemon_cpu_s = 0;   // job + server: process - in-process client threads
  int iterations = 0;
  long long events_delivered = 0;  // summed over watchers
  long long min_fast_events = 0;
  long long slow_coalesced = 0;
  long long min_iterations_represented = 0;
  int final_state = 0;
  int streams_not_ok = 0;
};

RunResult RunOnce(SessionManager& manager, sltune::server::TunerServer& server, const Settings& settings,
                  const std::string& spec_kind, const std::string& where, bool watched) {
  v1::CreateSessionRequest create;
  create.set_name("watchers bench");
  create.set_rig("sim:board");
  *create.mutable_spec() = BenchSpec(spec_kind, settings);
  create.set_checkpoint_interval(1000000);  // checkpoints are not what is measured
  auto session = manager.Create(create);
  if (!session.ok()) {
    std::cerr << "CreateSession: " << session.status().ToString() << "\n";
    std::exit(1);
  }
  const std::string id = session->id();
  const std::string address = server.addresses().front();

  std::unique_ptr<Watchers> threads;
  std::unique_ptr<ChildWatchers> child;
  if (watched && where == "in-process") {
    threads = std::make_unique<Watchers>(address, id, settings);
    threads->WaitOpened(settings.watchers);
  } else if (watched) {
    child = std::make_unique<ChildWatchers>(address, id, settings);
    if (!child->WaitOpened()) {
      std::cerr << "the watcher process did not start\n";
      std::exit(1);
    }
  }
  while (watched && server.service().open_watch_streams() < settings.watchers)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));

  const double cpu_before = ProcessCpuSeconds();
  if (auto started = manager.Start(id); !started.ok()) {
    std::cerr << "StartSession: " << started.status().ToString() << "\n";
    std::exit(1);
  }
  int iterations = 0;
  for (;;) {
    auto now = manager.Get(id);
    if (!now.ok()) std::exit(1);
    const auto state = now->state();
    iterations = now->iteration();
    if (state == v1::SESSION_STATE_FINISHED) break;
    if (state == v1::SESSION_STATE_FAILED) {
      std::cerr << "session failed: " << now->error() << "\n";
      std::exit(1);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }

  RunResult result;
  result.iterations = iterations;
  json tally = json::object();
  if (threads) tally = threads->Join().ToJson();
  if (child) tally = child->Join();
  // After the clients are done: the CPU they cost is counted, whether the
  // daemon spent it before or after the session's end.
  result.process_cpu_s = ProcessCpuSeconds() - cpu_before;
  if (watched && tally.empty()) {
    std::cerr << "the watcher process failed\n";
    std::exit(1);
  }
  if (watched) {
    result.events_delivered = tally.value("fast_events", 0LL) + tally.value("slow_events", 0LL);
    result.min_fast_events = tally.value("min_fast_events", 0LL);
    result.slow_coalesced = tally.value("slow_coalesced", 0LL);
    result.final_state = tally.value("final_state", 0);
    result.min_iterations_represented = tally.value("min_iterations_represented", 0LL);
    result.streams_not_ok = tally.value("not_ok", 0);
    // Child: its whole process; in-process: the client threads' own time
    // (gRPC's shared threads serve both sides here and count as the daemon's).
    result.client_cpu_s = child ? tally.value("process_cpu_s", 0.0) : tally.value("cpu_s", 0.0);
  }
  result.daemon_cpu_s = result.process_cpu_s - (threads ? result.client_cpu_s : 0.0);
  result.iterations_per_s = RateFromHistory(manager, id, settings.warmup);
  (void)manager.Delete(id);
  return result;
}

json RunVariant(SessionManager& manager, sltune::server::TunerServer& server, const Settings& settings,
                const std::string& variant, bool* all_delivered) {
  const std::string spec_kind = variant.substr(0, variant.find('/'));
  const std::string where = variant.substr(variant.find('/') + 1);
  // One discarded run warms up caches, thread pools and the scene. Then
  // pairs in alternating order (AB, BA, ...), so that neither condition
  // always follows the other and drift in the machine's load hits both alike.
  (void)RunOnce(manager, server, settings, spec_kind, where, false);
  std::vector<double> unwatched, watched, ratios, loads;
  std::vector<double> unwatched_daemon_ms, watched_daemon_ms, watched_client_ms, fanout_us;
  std::vector<double> unwatched_process_ms, watched_process_ms;
  std::vector<long long> min_fast_events, slow_coalesced, delivered, represented;
  std::vector<int> final_states;
  int streams_not_ok = 0;
  for (int r = 0; r < settings.repeats; ++r) {
    loads.push_back(LoadAverage());
    RunResult alone, observed;
    if (r % 2 == 0) {
      alone = RunOnce(manager, server, settings, spec_kind, where, false);
      observed = RunOnce(manager, server, settings, spec_kind, where, true);
    } else {
      observed = RunOnce(manager, server, settings, spec_kind, where, true);
      alone = RunOnce(manager, server, settings, spec_kind, where, false);
    }
    unwatched.push_back(alone.iterations_per_s);
    watched.push_back(observed.iterations_per_s);
    ratios.push_back(alone.iterations_per_s > 0 ? observed.iterations_per_s / alone.iterations_per_s : 0);
    unwatched_daemon_ms.push_back(1000.0 * alone.daemon_cpu_s / std::max(1, alone.iterations));
    watched_daemon_ms.push_back(1000.0 * observed.daemon_cpu_s / std::max(1, observed.iterations));
    unwatched_process_ms.push_back(1000.0 * alone.process_cpu_s / std::max(1, alone.iterations));
    watched_process_ms.push_back(1000.0 * observed.process_cpu_s / std::max(1, observed.iterations));
    watched_client_ms.push_back(1000.0 * observed.client_cpu_s / std::max(1, observed.iterations));
    // The daemon's extra CPU per event written to one watcher.
    fanout_us.push_back(observed.events_delivered > 0
                            ? 1e6 * (observed.daemon_cpu_s - alone.daemon_cpu_s * observed.iterations /
                                                                  std::max(1, alone.iterations)) /
                                  static_cast<double>(observed.events_delivered)
                            : 0);
    min_fast_events.push_back(observed.min_fast_events);
    slow_coalesced.push_back(observed.slow_coalesced);
    delivered.push_back(observed.events_delivered);
    represented.push_back(observed.min_iterations_represented);
    final_states.push_back(observed.final_state);
    streams_not_ok += observed.streams_not_ok;
    // Watchers open before the start, so each must account for every iteration.
    if (observed.final_state != settings.watchers || observed.streams_not_ok != 0 ||
        observed.min_iterations_represented != observed.iterations)
      *all_delivered = false;
    std::cerr << variant << " run " << r + 1 << "/" << settings.repeats << ": unwatched " << alone.iterations_per_s
              << " it/s, watched " << observed.iterations_per_s << " it/s, final state at "
              << observed.final_state << "/" << settings.watchers << " watchers (load " << loads.back() << ")\n";
  }
  const double median_unwatched = Median(unwatched), median_watched = Median(watched);
  const double ratio = median_unwatched > 0 ? median_watched / median_unwatched : 0;
  return {
      {"variant", variant},
      {"spec", spec_kind == "fast" ? json{{"num_patterns", 2}, {"decoder", "zncc"}, {"minibatch_fraction", 0.05},
                                          {"iterations", settings.iterations}, {"jacobian", "once"}}
                                   : json{{"defaults", true}, {"iterations", settings.default_iterations}}},
      {"watchers_run", where == "child" ? "child process, nice " + std::to_string(settings.child_nice)
                                        : std::string("threads of the daemon's process")},
      {"unwatched_iterations_per_s", unwatched},
      {"watched_iterations_per_s", watched},
      {"ratio_per_repeat", ratios},
      {"median_unwatched_iterations_per_s", median_unwatched},
      {"median_watched_iterations_per_s", median_watched},
      {"ratio", ratio},
      {"meets_target", ratio >= 0.90},
      {"daemon_cpu_ms_per_iteration_unwatched", unwatched_daemon_ms},
      {"daemon_cpu_ms_per_iteration_watched", watched_daemon_ms},
      {"client_cpu_ms_per_iteration", watched_client_ms},
      // This process's CPU (with in-process clients: theirs too), as the earlier bench reported it.
      {"process_cpu_ms_per_iteration_unwatched", unwatched_process_ms},
      {"process_cpu_ms_per_iteration_watched", watched_process_ms},
      {"median_daemon_cpu_us_per_event_and_watcher", Median(fanout_us)},
      {"events_delivered", delivered},
      {"min_events_per_fast_watcher", min_fast_events},
      {"slow_watchers_coalesced_events", slow_coalesced},
      {"min_iterations_accounted_per_watcher", represented},
      {"watchers_with_final_state", final_states},
      {"streams_not_ok", streams_not_ok},
      {"load_average_1min", loads},
  };
}

int ParseInt(int argc, char** argv, int& i) {
  if (i + 1 >= argc) {
    std::cerr << argv[i] << ": needs a value\n";
    std::exit(2);
  }
  return std::atoi(argv[++i]);
}

}  // namespace

int main(int argc, char** argv) {
  // First, so that every thread this program starts inherits it (float_environment.h).
  sltune::core::FlushDenormals();
  if (argc == 9 && std::string(argv[1]) == "--client") return ClientMain(argv + 2);
  Settings settings;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--repeats") {
      settings.repeats = std::max(1, ParseInt(argc, argv, i));
    } else if (arg == "--iterations") {
      settings.iterations = std::max(settings.warmup + 10, ParseInt(argc, argv, i));
    } else if (arg == "--default-iterations") {
      settings.default_iterations = std::max(settings.warmup + 10, ParseInt(argc, argv, i));
    } else if (arg == "--watchers") {
      settings.watchers = std::max(1, ParseInt(argc, argv, i));
    } else if (arg == "--slow") {
      settings.slow = std::max(0, ParseInt(argc, argv, i));
    } else if (arg == "--watch-rate" && i + 1 < argc) {
      settings.watch_rate_hz = std::atof(argv[++i]);
    } else if (arg == "--child-nice") {
      settings.child_nice = std::clamp(ParseInt(argc, argv, i), 0, 19);
    } else if (arg == "--variants" && i + 1 < argc) {
      settings.variants.clear();
      std::stringstream list(argv[++i]);
      for (std::string v; std::getline(list, v, ',');) {
        if (v != "fast/in-process" && v != "fast/child" && v != "default/in-process" && v != "default/child") {
          std::cerr << "unknown variant " << v << "\n";
          return 2;
        }
        settings.variants.push_back(v);
      }
    } else {
      std::cerr << "usage: sltune_watchers_bench [--repeats R] [--iterations I] [--default-iterations J] "
                   "[--watchers W] [--slow S] [--variants LIST] [--child-nice N] [--watch-rate HZ]\n";
      return 2;
    }
  }

  // The engine's log goes to stderr, like sltuned's: stdout is the JSON report.
  spdlog::set_default_logger(spdlog::stderr_logger_mt("bench"));
  spdlog::set_level(spdlog::level::warn);

  std::string dir_template = (std::filesystem::temp_directory_path() / "sltw-XXXXXX").string();
  if (::mkdtemp(dir_template.data()) == nullptr) return 1;
  const std::filesystem::path dir = dir_template;

  sltune::server::DaemonOptions options;
  options.state_dir = dir / "state";
  options.max_running_virtual = 1;
  auto manager = SessionManager::Open(options);
  if (!manager.ok()) {
    std::cerr << manager.status().ToString() << "\n";
    return 1;
  }
  sltune::server::ServerOptions server_options;
  server_options.unix_socket = (dir / "sltuned.sock").string();
  auto server = sltune::server::TunerServer::Start(**manager, server_options);
  if (!server.ok()) {
    std::cerr << server.status().ToString() << "\n";
    return 1;
  }

  bool all_delivered = true;
  json variants = json::array();
  for (const std::string& variant : settings.variants)
    variants.push_back(RunVariant(**manager, **server, settings, variant, &all_delivered));
  json ratios = json::object();
  for (const json& v : variants) ratios[v["variant"].get<std::string>()] = v["ratio"];
  const json report = {
      {"bench", "watchers"},
      {"rig", "sim:board"},
      {"warmup_iterations_excluded", settings.warmup},
      {"watchers", settings.watchers},
      {"slow_watchers", std::min(settings.slow, settings.watchers)},
      {"slow_watcher_delay_ms", settings.slow_delay_ms},
      {"watch_rate_hz", settings.watch_rate_hz < 0 ? json("daemon default (10)") : json(settings.watch_rate_hz)},
      {"repeats", settings.repeats},
      {"target_ratio", 0.90},
      {"ratios", ratios},
      {"every_watcher_got_the_final_state", all_delivered},
      {"variants", variants},
  };
  std::cout << report.dump(2) << "\n";

  (*server)->BeginShutdown();
  (*manager)->Shutdown();
  (*server)->Shutdown(std::chrono::system_clock::now() + std::chrono::seconds(10));
  server->reset();
  manager->reset();
  std::error_code ignored;
  std::filesystem::remove_all(dir, ignored);
  return all_delivered ? 0 : 1;
}
