// The files a scan ends in (docs/scanning.md), in the formats other tools
// read: a binary PLY point cloud, a 16-bit millimetre depth PNG with its
// float32 .npy, Open3D's PinholeCameraIntrinsic JSON and a preview picture.
// The geometry comes from the daemon (ScanGeometry); the client only writes it.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "sltune/client/formats.h"
#include "sltune/scan/depth_score.h"
#include "sltune/v1/tuner.pb.h"

namespace sltune::client {

// cloud.ply, depth.png, depth.npy, intrinsics.json and cloud.png in `dir`
// (created), encoded by sltune/scan/scan_outputs.h (the formats'
// one home, docs/scanning.md); returns the paths written.
std::vector<std::filesystem::path> WriteScanFiles(const std::filesystem::path& dir, const v1::ScanGeometry& geometry,
                                                  const v1::FloatImage& intensity);

// A captured frame as PNG, losslessly for the integer formats: GRAY8 as an
// 8-bit PNG, GRAY16_LE as a 16-bit one with the raw levels (decode it again
// with --bit-depth = the frame's bit depth); a float frame is rounded to 16
// bits. `sltune decode` reads these back.
std::string FrameToPng(const v1::Frame& frame);

// A scan's depth against a virtual rig's (ScanRequest.return_truth):
// scan::ScoreDepth over the two images.
scan::DepthScore ScoreDepth(const v1::FloatImage& depth, const v1::FloatImage& truth);

}  // namespace sltune::client
