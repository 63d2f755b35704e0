// Camera frames as bytes: the one codec of every frame that crosses a wire.
// The RigAgent protocol (rig.proto, FrameFormat) sends each CameraImage in the
// most compact format that reproduces every pixel bit for bit, and the Tuner
// API's Frame (tuner.proto, PixelFormat, same numbers) is decoded by the same
// function. No gRPC or protobuf here, so both protocols, both sides and the
// tests share one definition of the pixel mapping and of what is refused.
#pragma once

#include <string>
#include <string_view>

#include "sltune/core/status.h"
#include "sltune/devices/rig.h"

namespace sltune::devices {

// Numerically equal to sltune.v1.FrameFormat and to sltune.v1.PixelFormat.
enum class FrameFormat { kUnspecified = 0, kGray8 = 1, kGray16Le = 2, kFloat32Le = 3 };
const char* FrameFormatName(FrameFormat format);
int BytesPerPixel(FrameFormat format);  // 0 for kUnspecified

struct EncodedFrame {
  FrameFormat format = FrameFormat::kUnspecified;
  int width = 0;
  int height = 0;
  int bit_depth = 8;
  std::string data;  // width * height * BytesPerPixel(format) bytes
};

// The normalised intensity of raw level `level` at `bit_depth` bits, as the
// protocol defines it: float(level) * (1.0f / float(2^bit_depth - 1)).
float NormalisedLevel(int level, int bit_depth);

// GRAY8 (bit depth <= 8) or GRAY16_LE (<= 16) when every pixel is exactly
// NormalisedLevel(r, bit_depth) for some r; FLOAT32_LE otherwise (any float
// camera, or values an integer format cannot reproduce).
EncodedFrame EncodeFrame(const CameraImage& image);

// The inverse: validates the size, the bit depth and every value (integer
// levels within 2^bit_depth - 1, floats finite and in [0, 1]); the message
// names what is wrong.
core::StatusOr<CameraImage> DecodeFrame(FrameFormat format, int width, int height, int bit_depth,
                                        std::string_view data);

}  // namespace sltune::devices
