// What a scan gives other programs, as bytes (the callers write the files):
// a PLY point cloud, the depth map as a 16-bit PNG and as a float32 .npy,
// the camera intrinsics in Open3D's layout, and a PNG preview of the cloud.
// SCANNING.md, "Outputs others read"; docs/calibration.md.
//
// Every encoder of a DepthMap refuses (INVALID_ARGUMENT) a map that is not
// consistent, as Triangulate makes them: sides in kDeviceSideRange, depth_m
// of width x height values, points and pixel_index of one length, each index
// inside the map.
#pragma once

#include <string>
#include <vector>

#include <opencv2/core/types.hpp>

#include "sltune/core/status.h"
#include "sltune/scan/calibration.h"
#include "sltune/scan/triangulation.h"

namespace sltune::scan {

// PLY, "format binary_little_endian 1.0", "element vertex N" with float x y
// z (metres, camera frame), with `normals` float nx ny nz (one per point, as
// EstimateNormals gives them; 0 0 0 = unknown), and uchar red green blue: the
// grey of `intensity` (width x height row-major, [0, 1], clamped; NaN -> 0)
// at the point's pixel, replicated, so that Open3D, MeshLab and CloudCompare
// show it. An empty `intensity` gives white points, empty `normals` no normal
// properties. Errors: INVALID_ARGUMENT when `intensity` is neither empty nor
// width x height, or `normals` neither empty nor one per point.
core::StatusOr<std::string> EncodePly(const DepthMap& map, const std::vector<float>& intensity,
                                      const std::vector<cv::Point3f>& normals = {});

// 16-bit greyscale PNG, width x height: camera z in whole millimetres
// (rounded to nearest), 0 = no value (Open3D's default depth_scale 1000
// reads it back in metres). A depth that would not fit, beyond kMaxPngDepthM
// (65.535 m) or below 0.5 mm, is refused (OUT_OF_RANGE, with the count), not
// dropped: a depth map that silently loses points misleads whatever fuses it.
// Triangulate's max_depth_m (default 20 m) keeps every depth inside.
core::StatusOr<std::string> EncodeDepthPng(const DepthMap& map);

// NumPy .npy (format 1.0): float32 little-endian ('<f4'), C order, shape
// (height, width), camera z in metres, NaN = none.
core::StatusOr<std::string> EncodeDepthNpy(const DepthMap& map);

// The camera's intrinsics in the JSON layout Open3D's PinholeCameraIntrinsic
// reads and writes (o3d.io.read_pinhole_camera_intrinsic): width, height and
// "intrinsic_matrix", the 3 x 3 matrix's 9 numbers in COLUMN-major order
// ([fx, 0, 0, 0, fy, 0, cx, cy, 1]). Open3D's model has no distortion: a
// camera with distortion back-projects the depth map only approximately
// through it (the PLY's points are exact).
std::string EncodeOpen3dIntrinsics(const Calibration& calibration);

// A PNG of the points seen from a fixed oblique viewpoint: the camera orbited
// kPreviewYawDeg about the vertical and kPreviewPitchDeg about the horizontal
// axis through the cloud's median point, orthographic, fitted to the
// cloud's 1st-99th percentiles; coloured by camera z (cv::COLORMAP_TURBO over
// the 2nd-98th percentiles, near = red), nearest point wins each pixel
// (z-buffer). From 368 x 132 pixels on, the labels (point count, depth range)
// sit in a band above the cloud and a colour bar in metres in a margin to its
// right, where no point can cover them; a smaller preview is all cloud, with
// the labels written over it. An empty cloud gives
// a dark image saying "no points". Errors: INVALID_ARGUMENT for a side of
// `size` outside kPreviewSideRange. Cost: a sort-free pass over the points,
// two partial sorts for the percentiles (~20 ms for 300 000 points).
inline constexpr double kPreviewYawDeg = 30.0;
inline constexpr double kPreviewPitchDeg = 20.0;
core::StatusOr<std::string> RenderCloudPreview(const DepthMap& map, cv::Size size = {640, 480});

}  // namespace sltune::scan
