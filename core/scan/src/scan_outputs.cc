// The byte encoders of scan_outputs.h (the preview is cloud_preview.cc).
#include "sltune/scan/scan_outputs.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "depth_map_check.h"

namespace sltune::scan {

namespace {

// Appends `value`'s bytes in little-endian order, whatever the host's.
template <typename T>
void AppendLittleEndian(std::string* out, T value) {
  unsigned char bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));
  if constexpr (std::endian::native == std::endian::big) std::reverse(bytes, bytes + sizeof(T));
  out->append(reinterpret_cast<const char*>(bytes), sizeof(T));
}

std::uint8_t GreyByte(float intensity) {
  if (!(intensity > 0.0f)) return 0;  // NaN too
  return static_cast<std::uint8_t>(std::lround(std::min(intensity, 1.0f) * 255.0f));
}

}  // namespace

core::StatusOr<std::string> EncodePly(const DepthMap& map, const std::vector<float>& intensity,
                                      const std::vector<cv::Point3f>& normals) {
  SLTUNE_RETURN_IF_ERROR(internal::CheckDepthMap(map));
  if (!intensity.empty() && intensity.size() != map.depth_m.size())
    return core::InvalidArgument("intensity must be empty or hold width x height = " +
                                 std::to_string(map.depth_m.size()) + " values, got " + std::to_string(intensity.size()));
  if (!normals.empty() && normals.size() != map.points.size())
    return core::InvalidArgument("normals must be empty or hold one per point = " + std::to_string(map.points.size()) +
                                 ", got " + std::to_string(normals.size()));
  const bool with_normals = !normals.empty();
  std::string out = "ply\n"
                    "format binary_little_endian 1.0\n"
                    "comment sltune scan: camera frame, metres\n"
                    "element vertex " +
                    std::to_string(map.points.size()) +
                    "\n"
                    "property float x\n"
                    "property float y\n"
                    "property float z\n" +
                    std::string(with_normals ? "property float nx\n"
                                               "property float ny\n"
                                               "property float nz\n"
                                             : "") +
                    "property uchar red\n"
                    "property uchar green\n"
                    "property uchar blue\n"
                    "end_header\n";
  out.reserve(out.size() + map.points.size() * (with_normals ? 27 : 15));
  for (std::size_t i = 0; i < map.points.size(); ++i) {
    AppendLittleEndian(&out, map.points[i].x);
    AppendLittleEndian(&out, map.points[i].y);
    AppendLittleEndian(&out, map.points[i].z);
    if (with_normals) {
      AppendLittleEndian(&out, normals[i].x);
      AppendLittleEndian(&out, normals[i].y);
      AppendLittleEndian(&out, normals[i].z);
    }
    const std::uint8_t grey = intensity.empty() ? 255 : GreyByte(intensity[static_cast<std::size_t>(map.pixel_index[i])]);
    out.append(3, static_cast<char>(grey));
  }
  return out;
}

core::StatusOr<std::string> EncodeDepthPng(const DepthMap& map) {
  SLTUNE_RETURN_IF_ERROR(internal::CheckDepthMap(map));
  cv::Mat millimetres(map.height, map.width, CV_16UC1, cv::Scalar(0));
  long long too_far = 0, too_near = 0;
  for (int y = 0; y < map.height; ++y) {
    auto* row = millimetres.ptr<std::uint16_t>(y);
    for (int x = 0; x < map.width; ++x) {
      const float z = map.depth_m[static_cast<std::size_t>(y) * map.width + x];
      if (std::isnan(z)) continue;
      const double mm = std::round(static_cast<double>(z) * 1000.0);
      if (mm > 65535.0) {
        ++too_far;
      } else if (mm < 1.0) {
        ++too_near;
      } else {
        row[x] = static_cast<std::uint16_t>(mm);
      }
    }
  }
  if (too_far > 0 || too_near > 0) {
    return core::OutOfRange(std::to_string(too_far) + " depths beyond " + core::FormatNumber(kMaxPngDepthM) + " m and " +
                            std::to_string(too_near) +
                            " below 0.5 mm do not fit a 16-bit millimetre PNG (0 = no value); lower "
                            "TriangulationOptions::max_depth_m or use the .npy");
  }
  std::vector<unsigned char> bytes;
  try {
    if (!cv::imencode(".png", millimetres, bytes)) return core::Internal("PNG encoding of the depth map failed");
  } catch (const cv::Exception& e) {
    return core::Internal(std::string("PNG encoding of the depth map failed: ") + e.what());
  }
  return std::string(bytes.begin(), bytes.end());
}

core::StatusOr<std::string> EncodeDepthNpy(const DepthMap& map) {
  SLTUNE_RETURN_IF_ERROR(internal::CheckDepthMap(map));
  std::string header = "{'descr': '<f4', 'fortran_order': False, 'shape': (" + std::to_string(map.height) + ", " +
                       std::to_string(map.width) + "), }";
  // Magic (6) + version (2) + header length (2) + header, padded with spaces
  // and a final newline to a multiple of 64 bytes, as NumPy writes it.
  const std::size_t unpadded = 10 + header.size() + 1;
  header.append((64 - unpadded % 64) % 64, ' ');
  header += '\n';
  std::string out("\x93NUMPY\x01\x00", 8);
  AppendLittleEndian(&out, static_cast<std::uint16_t>(header.size()));
  out += header;
  out.reserve(out.size() + map.depth_m.size() * sizeof(float));
  for (float z : map.depth_m) AppendLittleEndian(&out, z);
  return out;
}

std::string EncodeOpen3dIntrinsics(const Calibration& calibration) {
  const DeviceIntrinsics& camera = calibration.camera;
  nlohmann::ordered_json j;
  j["width"] = camera.width;
  j["height"] = camera.height;
  // Open3D stores the Eigen matrix's data(), which is column-major.
  j["intrinsic_matrix"] = nlohmann::ordered_json::array();
  for (int column = 0; column < 3; ++column)
    for (int row = 0; row < 3; ++row) j["intrinsic_matrix"].push_back(camera.matrix(row, column));
  return j.dump(2) + "\n";
}

}  // namespace sltune::scan
