// The virtual rig's image formation (internal). Create() casts every camera
// ray once and caches, per pixel, what never changes between captures (the
// sub-column and sub-row coordinates, the direct and ambient gains, the
// indirect coefficients, the defocus level); Render() then pays per image only
// for the radiometry: pattern lookup, optional blurs, noise, response and
// quantisation. A scene with scripted poses gets one such cache per pose,
// built on the pose's first use and kept. docs/virtual-rig.md describes the
// model.
#pragma once

#include <cstdint>
#include <memory>
#include <mutex>
#include <span>
#include <vector>

#include "sltune/core/pattern_set.h"
#include "sltune/devices/rig.h"
#include "sltune/devices/sim/virtual_rig.h"

namespace sltune::devices::sim::internal {

class World;

// Everything static of one placement of the scene's objects (the scene as
// written, or one scripted pose), per pixel, row-major.
struct StaticFrame {
  SimTruth truth;
  std::vector<float> col;  // sub-column coordinate (0 where unlit)
  std::vector<float> row;  // sub-row coordinate clamped to [0, rows - 1] (0 where unlit)
  std::vector<float> a;    // direct gain: mean = a * radiance(coordinate) + b
  std::vector<float> b;    // ambient term
  std::vector<float> src;  // indirect source per unit radiance (0 = none; empty without indirect light)
  std::vector<float> recv;             // indirect receive gain
  std::vector<std::uint8_t> lvl;       // defocus level (lower of two); empty with one level
  std::vector<float> lvlw;             // weight of level lvl + 1
  std::vector<double> level_sigma;     // defocus sigma of each level (projector pixels)
  int num_levels = 1;
};

class Renderer {
 public:
  // `scene` must pass Scene::Check() (Create checks it again).
  static core::StatusOr<std::unique_ptr<Renderer>> Create(const Scene& scene);

  const Scene& scene() const { return scene_; }
  // The truth of the scene at `pose` (-1 = as written, else [0, scripted
  // poses - 1]): builds the pose's static frame on its first use.
  core::StatusOr<SimTruth> Truth(int pose) const;

  // One image per pattern into *out (resized). Patterns have the length of
  // options.axis (N columns or the projector's rows) and values in [0, 1];
  // options.pose is in [-1, scripted poses - 1]. Noise is seeded by (scene
  // seed, capture_index, pattern index, row): deterministic, independent of
  // the number of threads, the axis and the pose.
  core::Status Render(const core::PatternSet& patterns, const CaptureOptions& options, std::uint64_t capture_index,
                      std::vector<CameraImage>* out);
  // One image of a 2-D projector frame (a set-up frame: rows x columns values
  // in [0, 1], row-major) on the scene as written: the same radiometry as
  // Render, with the frame sampled at each pixel's (sub-column, sub-row) and
  // defocus as a round Gaussian. Noise seeded by (scene seed, capture_index).
  core::Status RenderImage(std::span<const float> frame, std::uint64_t capture_index, CameraImage* out);
  // The camera's exposure relative to the scene's camera.exposure (1 = as
  // written, the default: captures bit for bit as without it); scales the
  // light integrated before noise, saturation and quantisation.
  void set_exposure(float relative) { exposure_ = relative; }
  float exposure() const { return exposure_; }

 private:
  Renderer() = default;
  void BuildLuts();
  // The static frame of `placed` (the scene with its objects where they are
  // to be rendered), cast through `world`.
  void BuildStatic(const Scene& placed, const World& world, StaticFrame* frame) const;
  // The frame of `pose`: base_ for -1, else built on first use (thread-safe).
  core::StatusOr<const StaticFrame*> FrameOf(int pose) const;
  // The projector's radiance along the pattern (`length` values) for every
  // defocus level of `frame`: num_levels rows of length + 1 values (the last
  // repeats length - 1).
  void ProjectorRadiance(std::span<const float> pattern, const StaticFrame& frame, float* out) const;
  void RenderFused(const StaticFrame& frame, const float* coord, int stride, const core::PatternSet& patterns,
                   std::uint64_t capture_index, std::vector<CameraImage>* out);
  void RenderStaged(const StaticFrame& frame, const float* coord, int stride, const core::PatternSet& patterns,
                    std::uint64_t capture_index, std::vector<CameraImage>* out);
  void Indirect(const StaticFrame& frame);

  Scene scene_;
  int w_ = 0, h_ = 0, n_ = 0;
  bool has_indirect_ = false;  // some material scatters light beneath its surface
  StaticFrame base_;           // the scene as written

  // Scripted poses: one frame each, made by FrameOf when first needed.
  mutable std::mutex poses_mutex_;
  mutable std::vector<std::unique_ptr<const StaticFrame>> poses_;

  // Projector.
  std::vector<float> proj_lut_;        // 2^bits entries: quantised input -> radiance

  // Camera.
  bool noise_ = false, response_ = false;
  float k0_ = 0, k1_ = 0;              // variance = k1 * mean + k0 (full-scale units)
  std::vector<float> resp_lut_;        // response on [0, 1], kRespSize + 1 entries
  float qmax_ = 255.0f;
  float exposure_ = 1.0f;              // relative to the scene's (set_exposure)

  // Scratch (captures are serialised by the rig's state machine).
  std::vector<float> radiance_;        // K * num_levels * (length + 1)
  std::vector<float> mean_, srcf_;
};

}  // namespace sltune::devices::sim::internal
