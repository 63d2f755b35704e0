#include "sltune/devices/ground_truth.h"

#include "sltune/devices/imaging_adapter.h"

namespace sltune::devices {

core::StatusOr<core::GroundTruth> AcquireGroundTruth(Rig& rig, std::string_view owner,
                                                     const core::GroundTruthSpec& spec,
                                                     const CaptureOptions& options) {
  RigImagingSystem system(rig, owner, options);
  return core::AcquireGroundTruth(system, spec);
}

}  // namespace sltune::devices
