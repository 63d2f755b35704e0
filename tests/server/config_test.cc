// sltuned's configuration: defaults per environment, the JSON file (unknown
// keys, wrong types and broken JSON refused with the key or position), range
// checks naming the key, and flags overriding the file.
#include "config.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "tuner_service_test_util.h"

namespace sltune::server {
namespace {

using ::testing::HasSubstr;

DaemonConfig Defaults() {
  ConfigEnvironment env;
  env.home = "/home/ada";
  env.xdg_runtime_dir = "/run/user/1000";
  return DefaultConfig(env);
}

DaemonConfig Apply(const std::string& json) {
  auto config = ApplyConfigJson(json, "test.json", Defaults());
  EXPECT_TRUE(config.ok()) << config.status().ToString();
  return config.ok() ? *config : Defaults();
}

std::string ApplyError(const std::string& json) {
  auto config = ApplyConfigJson(json, "/etc/sltune/sltuned.json", Defaults());
  EXPECT_FALSE(config.ok());
  return config.ok() ? std::string() : config.status().message();
}

std::string CheckError(const DaemonConfig& config) {
  const core::Status status = config.Check();
  EXPECT_EQ(status.code(), core::StatusCode::kInvalidArgument) << status.ToString();
  return status.message();
}

TEST(ConfigDefaults, UserPathsFollowXdg) {
  ConfigEnvironment env;
  env.home = "/home/ada";
  EXPECT_EQ(DefaultStateDir(env), "/home/ada/.local/state/sltune");
  env.xdg_state_home = "/data/state";
  EXPECT_EQ(DefaultStateDir(env), "/data/state/sltune");
  env.xdg_state_home = "relative/ignored";  // the XDG spec ignores relative values
  EXPECT_EQ(DefaultStateDir(env), "/home/ada/.local/state/sltune");

  // Without a runtime dir: the system service's socket, where the CLI looks too.
  EXPECT_EQ(DefaultSocketPath(env), "/run/sltune/sltuned.sock");
  env.xdg_runtime_dir = "/run/user/1000";
  EXPECT_EQ(DefaultSocketPath(env), "/run/user/1000/sltune/sltuned.sock");
}

TEST(ConfigDefaults, RootAndSystemdDirectories) {
  ConfigEnvironment root;
  root.is_root = true;
  root.home = "/root";
  EXPECT_EQ(DefaultStateDir(root), "/var/lib/sltune");
  EXPECT_EQ(DefaultSocketPath(root), "/run/sltune/sltuned.sock");

  ConfigEnvironment service;  // a systemd unit with StateDirectory= and RuntimeDirectory=
  service.home = "/nonexistent";
  service.state_directory = "/var/lib/sltune";
  service.runtime_directory = "/run/sltune";
  service.xdg_runtime_dir = "/run/user/999";
  EXPECT_EQ(DefaultStateDir(service), "/var/lib/sltune");
  EXPECT_EQ(DefaultSocketPath(service), "/run/sltune/sltuned.sock");
}

TEST(ConfigDefaults, DefaultsPassCheckAndMatchTheEngine) {
  const DaemonConfig config = Defaults();
  EXPECT_TRUE(config.Check().ok()) << config.Check().ToString();
  EXPECT_EQ(config.listen, "/run/user/1000/sltune/sltuned.sock");
  EXPECT_TRUE(config.tcp.empty());  // TCP only when configured
  const DaemonOptions engine_defaults;
  const DaemonOptions options = config.ToDaemonOptions();
  EXPECT_EQ(options.max_running_virtual, engine_defaults.max_running_virtual);
  EXPECT_EQ(options.resume_interrupted, engine_defaults.resume_interrupted);
  EXPECT_EQ(options.default_checkpoint_interval, engine_defaults.default_checkpoint_interval);
  EXPECT_EQ(options.max_history_events, engine_defaults.max_history_events);
  EXPECT_DOUBLE_EQ(options.rig_open_timeout_s, engine_defaults.rig_open_timeout_s);
}

TEST(ConfigFile, EveryKeyIsRead) {
  const DaemonConfig config = Apply(R"({
    // comments are allowed
    "state_dir": "/srv/sltune",
    "max_running_virtual": 3,
    "resume_interrupted": false,
    "checkpoint_interval": 25,
    "max_history_events": 5000,
    "rigs": ["v4l2:/dev/video0"],
    "exclusive_rigs": ["sim:board"],
    "listen": "unix:/run/sltune/other.sock",
    "tcp": "0.0.0.0:50051",
    "tls_cert": "/etc/sltune/cert.pem",
    "tls_key": "/etc/sltune/key.pem",
    "token_file": "/etc/sltune/token",
    "max_message_mb": 128,
    "io_threads": 8,
    "compute_threads": 3,
    "shutdown_timeout_s": 30.5,
    "rig_open_timeout_s": 2.5,
    "log_level": "debug",
    "log_format": "journald"
  })");
  EXPECT_EQ(config.state_dir, "/srv/sltune");
  EXPECT_EQ(config.max_running_virtual, 3);
  EXPECT_FALSE(config.resume_interrupted);
  EXPECT_EQ(config.checkpoint_interval, 25);
  EXPECT_EQ(config.max_history_events, 5000);
  EXPECT_EQ(config.rigs, std::vector<std::string>{"v4l2:/dev/video0"});
  EXPECT_EQ(config.exclusive_rigs, std::vector<std::string>{"sim:board"});
  EXPECT_EQ(config.listen, "/run/sltune/other.sock");  // "unix:" stripped
  EXPECT_EQ(config.tcp, "0.0.0.0:50051");
  EXPECT_EQ(config.tls_cert, "/etc/sltune/cert.pem");
  EXPECT_EQ(config.tls_key, "/etc/sltune/key.pem");
  EXPECT_EQ(config.token_file, "/etc/sltune/token");
  EXPECT_EQ(config.max_message_mb, 128);
  EXPECT_EQ(config.io_threads, 8);
  EXPECT_EQ(config.compute_threads, 3);
  EXPECT_DOUBLE_EQ(config.shutdown_timeout_s, 30.5);
  EXPECT_DOUBLE_EQ(config.rig_open_timeout_s, 2.5);
  EXPECT_EQ(config.log_level, "debug");
  EXPECT_EQ(config.log_format, "journald");
  EXPECT_TRUE(config.Check().ok()) << config.Check().ToString();

  const DaemonOptions options = config.ToDaemonOptions();
  EXPECT_EQ(options.state_dir, "/srv/sltune");
  EXPECT_EQ(options.max_running_virtual, 3);
  EXPECT_FALSE(options.resume_interrupted);
  EXPECT_EQ(options.default_checkpoint_interval, 25);
  EXPECT_EQ(options.exclusive_rigs, std::vector<std::string>{"sim:board"});
  EXPECT_DOUBLE_EQ(options.rig_open_timeout_s, 2.5);
}

TEST(ConfigFile, KeysNotInTheFileKeepTheirDefaults) {
  const DaemonConfig config = Apply(R"({"max_running_virtual": 5})");
  EXPECT_EQ(config.max_running_virtual, 5);
  EXPECT_EQ(config.state_dir, Defaults().state_dir);
  EXPECT_EQ(config.checkpoint_interval, 50);
  EXPECT_EQ(Apply("{}").listen, Defaults().listen);
}

TEST(ConfigFile, UnknownKeyIsRefusedByNameWithASuggestion) {
  const std::string message = ApplyError(R"({"max_runing_virtual": 2})");
  EXPECT_THAT(message, HasSubstr("/etc/sltune/sltuned.json"));
  EXPECT_THAT(message, HasSubstr("unknown key \"max_runing_virtual\""));
  EXPECT_THAT(message, HasSubstr("did you mean \"max_running_virtual\"?"));
  EXPECT_THAT(message, HasSubstr("known keys:"));
  // Far from every key: no suggestion, still refused.
  EXPECT_THAT(ApplyError(R"({"colour": true})"), ::testing::Not(HasSubstr("did you mean")));
}

TEST(ConfigFile, WrongTypesNameTheKey) {
  EXPECT_THAT(ApplyError(R"({"max_running_virtual": "2"})"),
              HasSubstr("max_running_virtual: must be an integer, got \"2\""));
  EXPECT_THAT(ApplyError(R"({"max_running_virtual": 2.5})"), HasSubstr("max_running_virtual: must be an integer"));
  EXPECT_THAT(ApplyError(R"({"resume_interrupted": "yes"})"), HasSubstr("resume_interrupted: must be true or false"));
  EXPECT_THAT(ApplyError(R"({"rigs": "sim:board"})"), HasSubstr("rigs: must be an array of strings"));
  EXPECT_THAT(ApplyError(R"({"rigs": ["sim:board", 3]})"), HasSubstr("rigs[1]: must be a string, got 3"));
  EXPECT_THAT(ApplyError(R"({"state_dir": null})"), HasSubstr("state_dir: must be a string"));
  EXPECT_THAT(ApplyError(R"({"shutdown_timeout_s": "10"})"), HasSubstr("shutdown_timeout_s: must be a number"));
}

TEST(ConfigFile, BrokenJsonNamesThePathAndThePosition) {
  const std::string message = ApplyError("{\n  \"state_dir\": \"/srv\",\n  \"listen\" \"/x.sock\"\n}");
  EXPECT_THAT(message, HasSubstr("/etc/sltune/sltuned.json: not valid JSON"));
  EXPECT_THAT(message, HasSubstr("line 3, column"));
  EXPECT_THAT(message, ::testing::Not(HasSubstr("[json.exception")));
  EXPECT_THAT(ApplyError("[1, 2]"), HasSubstr("must be a JSON object of settings, got array"));
  EXPECT_THAT(ApplyError(""), HasSubstr("not valid JSON"));
  // nlohmann throws out_of_range (not parse_error) for a number beyond double:
  // found by fuzz_daemon_config, it used to end sltuned with std::terminate.
  EXPECT_THAT(ApplyError(R"({"tcp": 4444.4e44444444444})"), HasSubstr("not valid JSON: a number is out of range"));
}

TEST(ConfigFile, FileIsReadFromDisk) {
  testing::TempDir dir;
  const auto path = dir.path() / "sltuned.json";
  testing::WriteText(path, R"({"checkpoint_interval": 7})");
  auto config = ApplyConfigFile(path, Defaults());
  ASSERT_TRUE(config.ok()) << config.status().ToString();
  EXPECT_EQ(config->checkpoint_interval, 7);

  testing::WriteText(path, R"({"checkpoint_interval": 7,})");
  auto broken = ApplyConfigFile(path, Defaults());
  ASSERT_FALSE(broken.ok());
  EXPECT_THAT(broken.status().message(), HasSubstr(path.string()));
  EXPECT_THAT(broken.status().message(), HasSubstr("line 1, column"));

  auto missing = ApplyConfigFile(dir.path() / "absent.json", Defaults());
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.status().code(), core::StatusCode::kNotFound);
  EXPECT_THAT(missing.status().message(), HasSubstr("absent.json"));
}

TEST(ConfigCheck, RangesNameTheKeyAndTheRange) {
  DaemonConfig config = Defaults();
  config.max_running_virtual = 0;
  EXPECT_THAT(CheckError(config), HasSubstr("max_running_virtual: must be in [1, 64], got 0"));
  config = Defaults();
  config.max_running_virtual = 65;
  EXPECT_THAT(CheckError(config), HasSubstr("max_running_virtual: must be in [1, 64], got 65"));
  config = Defaults();
  config.checkpoint_interval = 0;
  EXPECT_THAT(CheckError(config), HasSubstr("checkpoint_interval: must be in [1, 1000000], got 0"));
  config = Defaults();
  config.max_history_events = 10;
  EXPECT_THAT(CheckError(config), HasSubstr("max_history_events: must be in [1000, 100000000]"));
  config = Defaults();
  config.max_message_mb = 4096;
  EXPECT_THAT(CheckError(config), HasSubstr("max_message_mb: must be in [1, 2047], got 4096"));
  config = Defaults();
  config.io_threads = 0;
  EXPECT_THAT(CheckError(config), HasSubstr("io_threads: must be in [1, 64]"));
  config = Defaults();
  config.compute_threads = 100;
  EXPECT_THAT(CheckError(config), HasSubstr("compute_threads: must be in [1, 64]"));
  config = Defaults();
  config.shutdown_timeout_s = 0;
  EXPECT_THAT(CheckError(config), HasSubstr("shutdown_timeout_s: must be in (0, 3600] seconds, got 0"));
  config = Defaults();
  config.rig_open_timeout_s = 0;
  EXPECT_THAT(CheckError(config), HasSubstr("rig_open_timeout_s: must be in (0, 3600] seconds, got 0"));
  config = Defaults();
  config.rig_open_timeout_s = 7200;
  EXPECT_THAT(CheckError(config), HasSubstr("rig_open_timeout_s: must be in (0, 3600] seconds, got 7200"));
  config = Defaults();
  config.log_level = "verbose";
  EXPECT_THAT(CheckError(config), HasSubstr("log_level: must be one of \"trace\""));
  config = Defaults();
  config.log_format = "json";
  EXPECT_THAT(CheckError(config), HasSubstr("log_format: must be one of \"auto\", \"color\", \"plain\", \"journald\""));
  config = Defaults();
  config.state_dir.clear();
  EXPECT_THAT(CheckError(config), HasSubstr("state_dir: required"));
  config = Defaults();
  config.rigs = {"v4l2:/dev/video0", "v4l2:/dev/video0"};
  EXPECT_THAT(CheckError(config), HasSubstr("rigs[1]: \"v4l2:/dev/video0\" is listed twice"));
  config = Defaults();
  config.exclusive_rigs = {""};
  EXPECT_THAT(CheckError(config), HasSubstr("exclusive_rigs[0]: must be a rig spec"));
}

TEST(ConfigCheck, OutOfIntRangeValuesFromJsonAreRefusedNotWrapped) {
  DaemonConfig config = Apply(R"({"max_running_virtual": 4294967297})");
  EXPECT_THAT(CheckError(config), HasSubstr("max_running_virtual: must be in [1, 64]"));
  config = Apply(R"({"checkpoint_interval": -99999999999})");
  EXPECT_THAT(CheckError(config), HasSubstr("checkpoint_interval: must be in [1, 1000000]"));
}

TEST(ConfigCheck, ListenersAndTheirSecurity) {
  DaemonConfig config = Defaults();
  config.listen.clear();
  EXPECT_THAT(CheckError(config), HasSubstr("at least one listener"));

  config = Defaults();
  config.listen = "/" + std::string(120, 'a') + ".sock";
  EXPECT_THAT(CheckError(config), HasSubstr("listen: a unix socket path is at most 107 bytes"));

  config = Defaults();
  config.tcp = "0.0.0.0:50051";
  EXPECT_THAT(CheckError(config), HasSubstr("tls_cert: required when tcp is set"));
  config.tls_cert = "/c.pem";
  EXPECT_THAT(CheckError(config), HasSubstr("tls_key: required when tcp is set"));
  config.tls_key = "/k.pem";
  EXPECT_THAT(CheckError(config), HasSubstr("token_file: required when tcp is set"));
  config.token_file = "/token";
  EXPECT_TRUE(config.Check().ok()) << config.Check().ToString();

  for (const std::string bad : {"50051", ":50051", "host:", "host:99999", "host:port", "::1:50051"}) {
    config.tcp = bad;
    EXPECT_THAT(CheckError(config), HasSubstr("tcp: must be HOST:PORT")) << bad;
  }
  for (const std::string good : {"127.0.0.1:0", "[::1]:50051", "localhost:65535"}) {
    config.tcp = good;
    EXPECT_TRUE(config.Check().ok()) << good << ": " << config.Check().ToString();
  }

  // TLS settings without TCP would be silently unused: refused.
  config = Defaults();
  config.token_file = "/token";
  EXPECT_THAT(CheckError(config), HasSubstr("token_file: only used with tcp"));
}

TEST(ConfigOverrides, FlagsOverrideTheFileAndAbsentFlagsDoNot) {
  DaemonConfig config = Apply(R"({"max_running_virtual": 3, "log_level": "debug", "rigs": ["a:1"]})");
  ConfigOverrides flags;
  flags.max_running_virtual = 5;
  flags.listen = "unix:/tmp/x.sock";
  flags.resume_interrupted = false;
  flags.rigs = std::vector<std::string>{"b:2", "c:3"};
  flags.rig_open_timeout_s = 3;
  ApplyOverrides(flags, &config);
  EXPECT_DOUBLE_EQ(config.rig_open_timeout_s, 3);
  EXPECT_EQ(config.max_running_virtual, 5);
  EXPECT_EQ(config.listen, "/tmp/x.sock");
  EXPECT_FALSE(config.resume_interrupted);
  EXPECT_EQ(config.rigs, (std::vector<std::string>{"b:2", "c:3"}));
  EXPECT_EQ(config.log_level, "debug");  // not given on the command line: the file's value stays
  EXPECT_EQ(config.checkpoint_interval, 50);
}

TEST(ConfigJson, PrintedConfigReadsBackTheSame) {
  DaemonConfig config = Apply(R"({"max_running_virtual": 3, "rigs": ["v4l2:/dev/video0"], "log_format": "plain"})");
  auto again = ApplyConfigJson(ConfigToJson(config), "printed", DaemonConfig{});
  ASSERT_TRUE(again.ok()) << again.status().ToString();
  EXPECT_EQ(ConfigToJson(*again), ConfigToJson(config));
}

}  // namespace
}  // namespace sltune::server
