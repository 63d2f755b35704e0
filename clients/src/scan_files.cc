#include "sltune/client/scan_files.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "commands.h"
#include "sltune/client/exit_codes.h"
#include "sltune/scan/calibration.h"
#include "sltune/scan/scan_outputs.h"
#include "sltune/scan/triangulation.h"

namespace sltune::client {
namespace {

// x y z triples as vectors (ScanGeometry's points and normals); the caller
// checked that the size is a multiple of 3.
std::vector<cv::Point3f> XyzVectors(const google::protobuf::RepeatedField<float>& xyz) {
  std::vector<cv::Point3f> vectors(static_cast<std::size_t>(xyz.size() / 3));
  for (std::size_t i = 0; i < vectors.size(); ++i) {
    const int at = static_cast<int>(3 * i);
    vectors[i] = {xyz.Get(at), xyz.Get(at + 1), xyz.Get(at + 2)};
  }
  return vectors;
}

// The daemon's normals (ScanGeometry.normals), one per point; empty from an
// older daemon.
std::vector<cv::Point3f> Normals(const v1::ScanGeometry& geometry) {
  if (geometry.normals_size() != geometry.points_size()) return {};
  return XyzVectors(geometry.normals());
}

// The daemon's answer as scan's DepthMap, refusing an inconsistent one.
scan::DepthMap ToDepthMap(const v1::ScanGeometry& geometry) {
  if (geometry.points_size() != 3 * geometry.point_pixels_size())
    throw CommandError(ExitCode::kServerError, "scan: " + std::to_string(geometry.points_size()) +
                                                   " point coordinates for " +
                                                   std::to_string(geometry.point_pixels_size()) +
                                                   " points (the daemon's answer is inconsistent)");
  scan::DepthMap map;
  map.width = geometry.depth().width();
  map.height = geometry.depth().height();
  map.depth_m.assign(geometry.depth().values().begin(), geometry.depth().values().end());
  map.pixel_index.assign(geometry.point_pixels().begin(), geometry.point_pixels().end());
  map.points = XyzVectors(geometry.points());  // 3 per pixel index, checked above
  return map;
}

// What scan's encoders refuse is the daemon's fault (an inconsistent map) or
// a depth the 16-bit PNG cannot hold (the message says so).
std::string Bytes(core::StatusOr<std::string> encoded, const char* what) {
  if (!encoded.ok()) throw CommandError(ExitCode::kServerError, std::string(what) + ": " + encoded.status().message());
  return std::move(*encoded);
}

}  // namespace

std::vector<std::filesystem::path> WriteScanFiles(const std::filesystem::path& dir, const v1::ScanGeometry& geometry,
                                                  const v1::FloatImage& intensity) {
  const scan::DepthMap map = ToDepthMap(geometry);
  scan::Calibration camera_only;  // EncodeOpen3dIntrinsics reads the camera's size and matrix
  camera_only.camera.width = geometry.camera().width();
  camera_only.camera.height = geometry.camera().height();
  camera_only.camera.matrix = cv::Matx33d(geometry.camera().fx(), 0, geometry.camera().cx(), 0, geometry.camera().fy(),
                                          geometry.camera().cy(), 0, 0, 1);
  MakeDirectory(dir);
  const std::vector<std::filesystem::path> written = {dir / "cloud.ply", dir / "depth.png", dir / "depth.npy",
                                                      dir / "intrinsics.json", dir / "cloud.png"};
  const std::vector<float> grey(intensity.values().begin(), intensity.values().end());
  WriteFile(written[0], Bytes(scan::EncodePly(map, grey, Normals(geometry)), "cloud.ply"));
  WriteFile(written[1], Bytes(scan::EncodeDepthPng(map), "depth.png"));
  WriteFile(written[2], Bytes(scan::EncodeDepthNpy(map), "depth.npy"));
  WriteFile(written[3], scan::EncodeOpen3dIntrinsics(camera_only));
  WriteFile(written[4], Bytes(scan::RenderCloudPreview(map), "cloud.png"));
  return written;
}

std::string FrameToPng(const v1::Frame& frame) {
  const std::size_t plane = static_cast<std::size_t>(frame.width()) * static_cast<std::size_t>(frame.height());
  const std::string& data = frame.data();
  switch (frame.format()) {
    case v1::PIXEL_FORMAT_GRAY8:
      if (data.size() == plane) return EncodePng8(frame.width(), frame.height(), {data.begin(), data.end()});
      break;
    case v1::PIXEL_FORMAT_GRAY16_LE:
    case v1::PIXEL_FORMAT_GRAY32F_LE: {
      const std::size_t bytes = frame.format() == v1::PIXEL_FORMAT_GRAY16_LE ? 2 : 4;
      if (data.size() != plane * bytes) break;
      Image16 image;
      image.width = frame.width();
      image.height = frame.height();
      image.pixels.resize(plane);
      for (std::size_t i = 0; i < plane; ++i) {
        const auto* p = reinterpret_cast<const unsigned char*>(data.data() + i * bytes);
        if (bytes == 2) {
          image.pixels[i] = static_cast<std::uint16_t>(p[0] | (p[1] << 8));
        } else {
          const std::uint32_t bits = p[0] | (p[1] << 8) | (p[2] << 16) | (static_cast<std::uint32_t>(p[3]) << 24);
          float value;
          std::memcpy(&value, &bits, sizeof value);
          image.pixels[i] = static_cast<std::uint16_t>(std::lround(65535.0f * std::clamp(value, 0.0f, 1.0f)));
        }
      }
      return EncodePng(image);
    }
    default: break;
  }
  throw CommandError(ExitCode::kServerError, "a captured frame of " + std::to_string(frame.width()) + " x " +
                                                 std::to_string(frame.height()) + " pixels holds " +
                                                 std::to_string(data.size()) + " bytes in format " +
                                                 std::to_string(static_cast<int>(frame.format())));
}

scan::DepthScore ScoreDepth(const v1::FloatImage& depth, const v1::FloatImage& truth) {
  return scan::ScoreDepth({depth.values().begin(), depth.values().end()}, {truth.values().begin(), truth.values().end()});
}

}  // namespace sltune::client
