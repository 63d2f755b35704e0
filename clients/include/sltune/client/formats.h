// File formats of the sltune CLI: pattern sets as JSON (docs/pattern-format.md),
// CSV, NumPy .npy and 16-bit PNG bands; float maps as .npy and 16-bit PNG.
// Everything here is pure (bytes in, bytes out) except ReadFile/WriteFile, so
// that the tests can check the exact bytes.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "sltune/v1/tuner.pb.h"

namespace sltune::client {

// Whole-file I/O; throw CommandError(kLocalIo) naming the path on failure.
std::string ReadFile(const std::filesystem::path& path);
// JSON text read from a file or a reply: its nesting bounded and its errors
// positions (core::ParseJsonInput); throws CommandError(kInvalid) naming
// `source` when it is not JSON.
nlohmann::json ParseJsonText(const std::string& text, const std::string& source);
// Writes to PATH.tmp, then renames: a reader never sees half a file.
void WriteFile(const std::filesystem::path& path, const std::string& bytes);

// A grey 16-bit image, row-major (OpenCV stays inside the library).
struct Image16 {
  int width = 0;
  int height = 0;
  std::vector<std::uint16_t> pixels;  // pixels[y * width + x]

  std::uint16_t at(int x, int y) const {
    return pixels[static_cast<std::size_t>(y) * static_cast<std::size_t>(width) + static_cast<std::size_t>(x)];
  }
};
std::string EncodePng(const Image16& image);
// Throws CommandError(kInvalid) unless `bytes` is a 16-bit grey PNG.
Image16 DecodePng16(const std::string& bytes);
// A camera image for Decode from the bytes of a PNG (or any format OpenCV
// reads): grey 8 or 16 bit, colour converted to grey. `bit_depth` > 0 states a
// 16-bit image's significant bits (the daemon checks the levels). Throws
// CommandError(kInvalid) naming `source` when the bytes are not such an image.
v1::Frame FrameFromImage(const std::string& bytes, const std::string& source, int bit_depth);
// An 8-bit grey PNG (camera frames in tests and examples).
std::string EncodePng8(int width, int height, const std::vector<std::uint8_t>& pixels);

// Shortest decimal text that reads back as the same float ("0.1", "1e-07").
std::string FloatText(float value);

// ---- pattern sets ---------------------------------------------------------------

// The JSON export (docs/pattern-format.md): {"format": "sltune-patterns",
// "version": 1, "num_patterns": K, "num_columns": N, "patterns": [[N values] x K],
// provenance fields}. Values are written as the shortest text of each float, so
// PatternsFromJson(PatternsToJson(p)) == p exactly.
std::string PatternsToJson(const v1::PatternSet& patterns);
// Throws CommandError(kInvalid) naming the offending field ("patterns[2][17]").
// `source` names the file in messages.
v1::PatternSet PatternsFromJson(const std::string& text, const std::string& source = "patterns");

// "column,pattern_0,...,pattern_{K-1}" then N rows "n,v0,...".
std::string PatternsToCsv(const v1::PatternSet& patterns);
v1::PatternSet PatternsFromCsv(const std::string& text);

// Image of N x (K * band_height) pixels, 16-bit: band k holds pattern k, each
// column constant, value round(v * 65535).
Image16 PatternsToBands(const v1::PatternSet& patterns, int band_height);
// Inverse of PatternsToBands (reads the first row of each band).
v1::PatternSet PatternsFromBands(const Image16& image, int num_patterns);
// PNG bytes of PatternsToBands.
std::string PatternsToPng(const v1::PatternSet& patterns, int band_height);

// ---- projector frames (`patterns get --format frames`) --------------------------------

// Pattern k as an 8-bit projector shows it: an N x `rows` grey PNG, column c
// at core::ProjectorLevel(value, 8) on every row, for other software to play.
std::string PatternFramePng(const v1::PatternSet& patterns, int k, int rows);
// "pattern_00.png", ... (two digits: K <= 32).
std::string PatternFrameName(int k);
// The folder's frames.json: format "sltune-pattern-frames", version 1,
// num_patterns, width (N), height (rows), bits (8), iteration, files (in order).
std::string PatternFramesManifest(const v1::PatternSet& patterns, int rows);

// ---- NumPy .npy (format version 1.0) ---------------------------------------------

// The 10-byte preamble plus the header dict, e.g. for shape (4, 1024):
// "\x93NUMPY\x01\x00" HEADER_LEN(uint16 LE) "{'descr': '<f4', 'fortran_order': False,
// 'shape': (4, 1024), }" padded with spaces and ended by '\n' so that the data
// starts at a multiple of 64 bytes.
std::string NpyHeader(const std::vector<std::size_t>& shape, const std::string& descr = "<f4");
// Header + little-endian float32 data, C order. values.size() must equal the
// product of the shape.
std::string EncodeNpyFloat32(const std::vector<float>& values, const std::vector<std::size_t>& shape);

struct NpyFloat32 {
  std::vector<std::size_t> shape;
  std::vector<float> values;
};
// Reads what EncodeNpyFloat32 writes (and NumPy's own '<f4', C-order v1/v2 files).
// Throws CommandError(kInvalid) with the reason.
NpyFloat32 DecodeNpyFloat32(const std::string& bytes);

// K x N float32.
std::string PatternsToNpy(const v1::PatternSet& patterns);

// ---- maps ------------------------------------------------------------------------

// Float maps for looking at: sltune/report/value_map.h (exact values go to .npy).
// Correspondence map as 16-bit: column + 1, 0 where undecided (column < 0).
Image16 ColumnMapToImage16(const std::vector<std::int32_t>& columns, int width, int height);

}  // namespace sltune::client
