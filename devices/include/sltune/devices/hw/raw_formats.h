// Camera buffer formats sltune turns into luminance: the conversions of the
// libcamera and GenICam cameras, by libcamera format name (and GenICam's PFNC
// name for the layouts libcamera has no name for), for anyone holding a raw
// frame buffer (tests, an agent's own capture code).
//
//   mono raw   R8, R10, R12 (16-bit little-endian containers), R10_CSI2P (packed);
//              GenICam's Mono16, Mono10p and Mono12p (bits packed least significant
//              first, no padding: a row of W pixels takes ceil(W bits / 8) bytes)
//   Bayer raw  S{RGGB,GRBG,GBRG,BGGR}{8,10,12,16}, ...10_CSI2P, ...12_CSI2P: each
//              2 x 2 cell averaged (linear, half resolution, the sensor's bit depth)
//   YUV        NV12, NV21, NV16, NV61, YUV420, YVU420, YUV422 (the Y plane),
//              YUYV, YVYU, UYVY, VYUY (the Y samples): 8 bits, as the ISP encodes them
//   RGB        RGB888, BGR888, [XA]RGB8888, [XA]BGR8888, RGB[XA]8888, BGR[XA]8888:
//              the mean of the three colour bytes
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "sltune/core/status.h"
#include "sltune/devices/rig.h"

namespace sltune::devices::hw {

struct RawFormatInfo {
  std::string name;    // libcamera's name, e.g. "SBGGR10_CSI2P"
  int bit_depth = 8;   // of the luminance
  bool bayer = false;  // binned 2 x 2: the image is half the buffer's size
  bool linear = true;  // raw sensor data (false: ISP-processed YUV / RGB)
};

// Every known format, in sltune's order of preference: mono raw, Bayer raw
// (deepest first), YUV, RGB.
const std::vector<RawFormatInfo>& RawFormats();
// NOT_FOUND for a format sltune cannot turn into luminance.
core::StatusOr<RawFormatInfo> FindRawFormat(std::string_view name);

// One frame: `data` holds the first plane, `height` rows of `stride` bytes of
// a `width` x `height` buffer. Values are raw / (2^bit_depth - 1).
core::StatusOr<CameraImage> RawToLuminance(std::span<const std::uint8_t> data, std::string_view format, int width,
                                           int height, int stride);

}  // namespace sltune::devices::hw
