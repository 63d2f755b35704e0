// Speed of the virtual rig (issue 3, section 5). Prints JSON: images per
// second for the board and objects presets at 640 x 480 with their default
// effects, and the cost of each optional effect as the ratio of its time per
// image to the plain board's, every case measured in the same run and
// interleaved repetition by repetition (machines here are shared and noisy).
//
//   sltune_sim_bench [--reps R] [--captures C] [--patterns K]
//
// Each repetition times C captures of K random patterns per case; the figure
// is the median over R repetitions after a warm-up capture.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "sltune/devices/rig.h"
#include "sltune/devices/sim/virtual_rig.h"
#include "sltune/core/float_environment.h"

namespace {

using sltune::core::PatternSet;
using sltune::devices::Rig;
namespace sim = sltune::devices::sim;
using Clock = std::chrono::steady_clock;

struct Case {
  std::string name;
  std::string what;  // effect description
  std::unique_ptr<Rig> rig;
  double setup_ms = 0;
  std::vector<double> seconds_per_image;
};

[[noreturn]] void Die(const std::string& message) {
  std::fprintf(stderr, "sltune_sim_bench: %s\n", message.c_str());
  std::exit(1);
}

sim::Scene Preset(const std::string& name) {
  auto scene = sim::LoadScene(name);
  if (!scene.ok()) Die(scene.status().ToString());
  return *scene;
}

Case Make(std::string name, std::string what, const sim::Scene& scene) {
  Case c;
  c.name = std::move(name);
  c.what = std::move(what);
  const auto t0 = Clock::now();
  auto rig = sim::CreateVirtualRig(scene);
  c.setup_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  if (!rig.ok()) Die(c.name + ": " + rig.status().ToString());
  c.rig = std::move(*rig);
  if (!c.rig->Acquire("bench").ok()) Die("acquire failed");
  return c;
}

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

}  // namespace

int main(int argc, char** argv) {
  // First, so that every thread this program starts inherits it (float_environment.h).
  sltune::core::FlushDenormals();
  int reps = 7, captures = 10, k = 4;
  for (int i = 1; i < argc; ++i) {
    auto value = [&](const char* flag) {
      if (i + 1 >= argc) Die(std::string(flag) + " needs a value");
      return std::atoi(argv[++i]);
    };
    if (!std::strcmp(argv[i], "--reps")) reps = std::max(1, value("--reps"));
    else if (!std::strcmp(argv[i], "--captures")) captures = std::max(1, value("--captures"));
    else if (!std::strcmp(argv[i], "--patterns")) k = std::clamp(value("--patterns"), 1, 32);
    else if (!std::strcmp(argv[i], "--help") || !std::strcmp(argv[i], "-h")) {
      std::printf("usage: sltune_sim_bench [--reps R] [--captures C] [--patterns K]\n");
      return 0;
    } else {
      Die(std::string("unknown option '") + argv[i] + "' (try --help)");
    }
  }

  const sim::Scene board = Preset("board");
  std::vector<Case> cases;
  cases.push_back(Make("board", "preset board, default effects (the yardstick)", board));
  cases.push_back(Make("objects", "preset objects, default effects", Preset("objects")));
  auto variant = [&](const char* name, const char* what, const std::function<void(sim::Scene&)>& change) {
    sim::Scene s = board;
    change(s);
    cases.push_back(Make(name, what, s));
  };
  variant("board_no_noise", "board without shot and read noise", [](sim::Scene& s) {
    s.camera.shot_noise = false;
    s.camera.read_noise = 0;
  });
  variant("projector_defocus_wide", "projector defocus sigma 3 columns (one blur level)",
          [](sim::Scene& s) { s.projector.defocus = 3.0; });
  variant("projector_defocus_depth", "depth-dependent projector defocus (slope 40 columns m, 16 levels)",
          [](sim::Scene& s) {
            s.projector.defocus_slope = 40.0;
            s.projector.focus_distance = 0.9;
          });
  variant("camera_gamma", "camera response gamma 2.2", [](sim::Scene& s) { s.camera.gamma = 2.2; });
  variant("camera_12bit", "12-bit camera", [](sim::Scene& s) { s.camera.bits = 12; });
  variant("vignetting", "vignetting 1 (full cos^4)", [](sim::Scene& s) { s.camera.vignetting = 1.0; });
  variant("lens_blur", "camera lens blur sigma 1 pixel", [](sim::Scene& s) { s.camera.lens_blur = 1.0; });
  variant("indirect", "indirect light: board material indirect 0.3, radius 12 x 12 pixels",
          [](sim::Scene& s) { s.objects[0].material.indirect = 0.3; });
  variant("all_effects", "every effect above at once", [](sim::Scene& s) {
    s.projector.defocus_slope = 40.0;
    s.projector.focus_distance = 0.9;
    s.camera.gamma = 2.2;
    s.camera.bits = 12;
    s.camera.vignetting = 1.0;
    s.camera.lens_blur = 1.0;
    s.objects[0].material.indirect = 0.3;
  });

  // Static set-up cost of every preset (ray casting, meshes, caches).
  nlohmann::json setup = nlohmann::json::object();
  for (const std::string& name : sim::PresetNames()) {
    const auto t0 = Clock::now();
    auto rig = sim::CreateVirtualRig(name);
    const double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    if (rig.ok()) setup[name] = {{"setup_ms", ms}};
    else setup[name] = {{"error", rig.status().ToString()}};
  }

  std::mt19937 gen(7);
  std::uniform_real_distribution<float> uni(0.0f, 1.0f);
  PatternSet patterns(k, board.projector.columns);
  for (float& v : patterns.values()) v = uni(gen);

  for (Case& c : cases)  // warm-up
    if (!c.rig->Capture("bench", patterns).ok()) Die(c.name + ": capture failed");
  for (int r = 0; r < reps; ++r)
    for (Case& c : cases) {
      const auto t0 = Clock::now();
      for (int i = 0; i < captures; ++i) {
        auto images = c.rig->Capture("bench", patterns);
        if (!images.ok()) Die(c.name + ": " + images.status().ToString());
      }
      c.seconds_per_image.push_back(std::chrono::duration<double>(Clock::now() - t0).count() / (captures * k));
    }

  const double base = Median(cases[0].seconds_per_image);
  nlohmann::json out;
  out["benchmark"] = "sltune_sim_bench";
  out["camera"] = std::to_string(board.camera.width) + "x" + std::to_string(board.camera.height);
  out["projector_columns"] = board.projector.columns;
  out["patterns_per_capture"] = k;
  out["captures_per_rep"] = captures;
  out["reps"] = reps;
  out["threads"] = cv::getNumThreads();
  out["hardware_threads"] = std::thread::hardware_concurrency();
  out["target_board_images_per_second"] = 200;
  nlohmann::json results = nlohmann::json::array();
  for (const Case& c : cases) {
    const double t = Median(c.seconds_per_image);
    results.push_back({{"case", c.name},
                       {"what", c.what},
                       {"ms_per_image", t * 1e3},
                       {"images_per_second", 1.0 / t},
                       {"ratio_to_board", t / base},
                       {"setup_ms", c.setup_ms}});
  }
  out["results"] = results;
  out["preset_setup"] = setup;
  out["board_meets_target"] = 1.0 / base >= 200.0;
  std::printf("%s\n", out.dump(2).c_str());
  return 0;
}
