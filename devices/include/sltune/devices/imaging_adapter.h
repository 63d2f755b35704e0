// Adapts a Rig (held by `owner`) to core's ImagingSystem, the black box the
// tuning loop, the Jacobian probes and the ground truth work through. Every
// capture uses the same CaptureOptions: along rows, core's "columns" are the
// projector's rows (num_columns() = projector_rows).
#pragma once

#include <string>
#include <string_view>

#include "sltune/core/imaging.h"
#include "sltune/devices/rig.h"

namespace sltune::devices {

class RigImagingSystem final : public core::ImagingSystem {
 public:
  // Borrows `rig`, which must outlive this object; the rig must be acquired by `owner`.
  RigImagingSystem(Rig& rig, std::string_view owner, const CaptureOptions& options = {});

  // The pattern length along options.axis: projector_columns or projector_rows.
  int num_columns() const override { return pattern_length_; }
  int width() const override { return description_.camera_width; }
  int height() const override { return description_.camera_height; }
  core::Status Capture(const core::PatternSet& patterns, std::vector<float>* images) override;
  // Captures made through this adapter so far.
  long long captures() const { return captures_; }

 private:
  Rig& rig_;
  std::string owner_;
  RigDescription description_;
  CaptureOptions options_;
  int pattern_length_ = 0;
  long long captures_ = 0;
};

}  // namespace sltune::devices
