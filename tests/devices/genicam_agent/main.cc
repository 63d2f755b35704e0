// sltune_genicam_test_agent SCENE: serves, as sltune-agent does (RigAgent on
// 127.0.0.1, plaintext loopback), the projector-camera rig of a GigE Vision
// camera whose frames come from the virtual rig SCENE (virtual_genicam_rig.h):
// `sltune calibrate` and `sltune scan` through a daemon reach the camera over
// GVCP and GVSP. Prints "listening on ADDRESS"; then each stdin line "pose N"
// moves the board to the scene's scripted pose N (-1: as it stands), as a
// person does between the interactive calibration's poses, and is answered
// "pose N". The end of stdin (or SIGTERM) stops it. Test-only.
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <csignal>
#include <cstdio>
#include <iostream>
#include <string>

#include "remote/agent_service.h"
#include "sltune/devices/rig.h"
#include "virtual_genicam_rig.h"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s SCENE (e.g. sim:calib)\n", argv[0]);
    return 2;
  }
  std::signal(SIGPIPE, SIG_IGN);
  spdlog::set_default_logger(spdlog::stderr_color_mt("genicam-test-agent"));  // stdout answers the test
  auto renderer = sltune::devices::CreateRig(argv[1]);
  if (!renderer.ok()) {
    std::fprintf(stderr, "%s: %s\n", argv[1], renderer.status().ToString().c_str());
    return 3;
  }
  auto made = sltune::devices::hw::testing::MakeVirtualGenicamRig(std::move(*renderer));
  if (!made.ok()) {
    std::fprintf(stderr, "the GigE Vision rig: %s\n", made.status().ToString().c_str());
    return 3;
  }
  sltune::devices::remote::AgentOptions options;
  options.listen = "127.0.0.1:0";
  options.insecure_loopback = true;
  auto server = sltune::devices::remote::AgentServer::Start(std::move((*made)->rig), options);
  if (!server.ok()) {
    std::fprintf(stderr, "%s\n", server.status().ToString().c_str());
    return 3;
  }
  std::printf("listening on %s\n", (*server)->address().c_str());
  std::fflush(stdout);
  std::string line;
  while (std::getline(std::cin, line)) {
    if (line.rfind("pose ", 0) != 0) continue;
    const int pose = std::stoi(line.substr(5));
    (*made)->set_pose(pose);
    std::printf("pose %d\n", pose);
    std::fflush(stdout);
  }
  (*server)->Shutdown(5.0);
  server->reset();  // the rig it serves reads the camera and the renderer below
  return 0;
}
