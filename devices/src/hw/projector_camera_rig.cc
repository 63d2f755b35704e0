// The projector-camera rig: set-up (latency, frame-code cells) and the
// show / wait / grab / verify loop of every capture (see the header).
#include "sltune/devices/hw/projector_camera_rig.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <mutex>
#include <numeric>
#include <opencv2/imgcodecs.hpp>

#include "sltune/core/format_number.h"
#include "sltune/devices/setup_frame.h"

namespace sltune::devices::hw {

core::Status ProjectorCameraRigOptions::Check() const {
  auto range = [](const char* field, int value, int lo, int hi) -> core::Status {
    if (value < lo || value > hi)
      return core::InvalidArgument(std::string(field) + " " + std::to_string(value) + " is outside [" +
                                   std::to_string(lo) + ", " + std::to_string(hi) + "]");
    return core::Status::Ok();
  };
  SLTUNE_RETURN_IF_ERROR(range("columns", columns, 0, core::kMaxColumns));
  SLTUNE_RETURN_IF_ERROR(range("code", code_rows, 0, 512));
  SLTUNE_RETURN_IF_ERROR(range("code_bits", code_bits, 2, 16));
  SLTUNE_RETURN_IF_ERROR(range("settle", settle_frames, 0, 30));
  SLTUNE_RETURN_IF_ERROR(range("retries", retries, 0, 100));
  SLTUNE_RETURN_IF_ERROR(range("latency", latency_frames, -1, 60));
  SLTUNE_RETURN_IF_ERROR(range("max_latency", max_latency_frames, 1, 120));
  SLTUNE_RETURN_IF_ERROR(range("flashes", flashes, 1, 15));
  if (flashes % 2 == 0) return core::InvalidArgument("flashes " + std::to_string(flashes) + " must be odd (a median)");
  if (!(min_contrast > 0 && min_contrast < 1))
    return core::InvalidArgument("min_contrast " + core::FormatNumber(min_contrast) + " is outside (0, 1)");
  return core::Status::Ok();
}

std::string ProjectorCameraRigStats::ToString() const {
  char text[512];
  std::snprintf(text, sizeof text,
                "latency %d frames, black %.3f, white %.3f, %lld patterns at %.2f Hz (camera %.2f Hz), "
                "%lld frames grabbed, %lld waited, %lld dropped (%lld stale, %lld unreadable, %lld by the camera), "
                "%lld patterns retried, %lld camera reconnects",
                latency_frames, black_level, white_level, patterns, capture_rate_hz, camera_rate_hz, frames_grabbed,
                frames_waited, dropped_frames, stale_frames, unreadable_frames, camera_discarded_frames,
                retried_patterns, camera_reconnects);
  return text;
}

namespace {

using Clock = std::chrono::steady_clock;

double Mean(const std::vector<float>& values) {
  return values.empty() ? 0.0 : std::accumulate(values.begin(), values.end(), 0.0) / static_cast<double>(values.size());
}

class ProjectorCameraRig final : public Rig {
 public:
  ProjectorCameraRig(std::unique_ptr<Projector> projector, std::unique_ptr<Camera> camera,
                     ProjectorCameraRigOptions options) :
      projector_(std::move(projector)), camera_(std::move(camera)), options_(std::move(options)) {}

  ~ProjectorCameraRig() override { (void)camera_->Stop(); }

  core::Status SetUp() {
    const int width = projector_->width(), height = projector_->height();
    columns_ = options_.columns == 0 ? width : options_.columns;
    if (columns_ > width || columns_ < core::kMinColumns)
      return core::InvalidArgument("columns " + std::to_string(columns_) + " must be in [" +
                                   std::to_string(core::kMinColumns) + ", " + std::to_string(width) +
                                   "] (the projector's width: patterns are shown 1:1, never scaled)");
    if (options_.code_rows > height / 4)
      return core::InvalidArgument("code " + std::to_string(options_.code_rows) + " rows is more than a quarter of "
                                   "the projector's " + std::to_string(height) + " rows");
    if (options_.code_rows > 0 && width < 8 * options_.code_bits)
      return core::InvalidArgument("the projector (" + std::to_string(width) + " pixels wide) is too narrow for " +
                                   std::to_string(options_.code_bits) + " frame-code bits");
    column_offset_ = (width - columns_) / 2;
    format_ = camera_->format();
    camera_exposure_ = camera_->exposure_us().ok();
    SLTUNE_RETURN_IF_ERROR(camera_->Start());
    SLTUNE_RETURN_IF_ERROR(MeasureLatency());
    if (options_.code_rows > 0) {
      core::Status calibrated = core::Status::Ok();
      // A stale frame during calibration leaves two cells indistinguishable; calibrating again fixes it.
      for (int attempt = 0; attempt < 3; ++attempt) {
        calibrated = CalibrateCode();
        if (calibrated.ok()) break;
      }
      SLTUNE_RETURN_IF_ERROR(calibrated);
    }
    if (!options_.record_folder.empty()) {
      std::error_code error;
      std::filesystem::create_directories(options_.record_folder, error);
      if (error)
        return core::InvalidArgument("record: cannot create folder '" + options_.record_folder + "': " +
                                     error.message());
    }
    return core::Status::Ok();
  }

  ProjectorCameraRigStats stats() const {
    std::lock_guard lock(stats_mutex_);
    return stats_;
  }

 protected:
  RigDescription DoDescribe() const override {
    RigDescription d;
    d.spec = options_.spec;
    d.kind = options_.kind;
    d.projector_columns = columns_;
    d.projector_rows = projector_->height() - options_.code_rows;
    d.camera_width = format_.width;
    d.camera_height = format_.height;
    d.bit_depth = format_.bit_depth;
    d.supports_rows = projector_->can_show_rows();
    d.supports_setup_frames = true;
    d.supports_exposure = camera_exposure_;
    return d;
  }

  // Set-up frames: 1-D ones as a capture shows them (centred columns, black
  // margins), the checker through the projector's 2-D frames; the frame-code
  // strip dark.
  core::Status DoShow(const SetupFrame& frame) override {
    const int band = projector_->height() - strip_rows();
    const std::vector<float> dark_strip = strip_rows() > 0 ? Uniform(0.0f) : std::vector<float>{};
    if (auto line = SetupFrameAsLine(frame, columns_, band)) {
      if (line->axis == PatternAxis::kRows) return Show(line->values, dark_strip, PatternAxis::kRows);
      std::vector<float> row(static_cast<std::size_t>(projector_->width()), 0.0f);
      std::copy(line->values.begin(), line->values.end(), row.begin() + column_offset_);
      return Show(row, dark_strip);
    }
    SLTUNE_RETURN_IF_ERROR(projector_->ShowImage(RenderSetupFrame(frame, columns_, band), column_offset_, columns_,
                                                 dark_strip, strip_rows()));
    ++sequence_;
    std::lock_guard lock(stats_mutex_);
    ++stats_.frames_shown;
    return core::Status::Ok();
  }

  // A frame exposed after the last Show: the latency and settle frames pass first.
  core::StatusOr<CameraImage> DoGrab() override {
    for (int i = 0; i < latency_ + options_.settle_frames; ++i) {
      auto waited = Grab(false);
      if (!waited.ok()) return waited.status();
    }
    auto frame = Grab(false);
    if (!frame.ok()) return frame.status();
    return std::move(frame->image);
  }

  core::StatusOr<ExposureSetting> DoExposure() override {
    auto range = camera_->exposure_us();
    if (!range.ok()) return range.status();
    ExposureSetting e;
    e.value_us = range->value;
    e.min_us = range->min;
    e.max_us = range->max;
    e.keep = "exposure=" + core::FormatNumber(std::round(range->value)) +
             " (a field of the rig spec: " + options_.kind + ":...?...&exposure=" +
             core::FormatNumber(std::round(range->value)) + ", docs/devices.md)";
    return e;
  }

  core::Status DoSetExposure(double exposure_us) override { return camera_->SetExposureUs(exposure_us); }

  core::StatusOr<std::vector<CameraImage>> DoCapture(const core::PatternSet& patterns,
                                                     const CaptureOptions& capture) override {
    const Clock::time_point start = Clock::now();
    std::vector<CameraImage> images;
    images.reserve(static_cast<std::size_t>(patterns.num_patterns()));
    core::Status status = core::Status::Ok();
    for (int k = 0; k < patterns.num_patterns() && status.ok(); ++k) {
      const std::span<const float> pattern = patterns.pattern(k);
      // Along columns the pattern is one frame row (centred, black margins);
      // along rows it is one value per frame row, drawn across the same columns.
      std::vector<float> row;
      if (capture.axis == PatternAxis::kColumns) {
        row.assign(static_cast<std::size_t>(projector_->width()), 0.0f);
        std::copy(pattern.begin(), pattern.end(), row.begin() + column_offset_);
      } else {
        row.assign(pattern.begin(), pattern.end());
      }
      // The first pattern of a capture may meet frames the camera queued while idle.
      const int budget = options_.retries + (k == 0 ? kIdleQueueFrames : 0);
      auto frame = ShowAndGrab(row, capture.axis, /*verify=*/true, budget);
      if (!frame.ok()) {
        status = core::Status(frame.status().code(), "pattern " + std::to_string(k) + ": " + frame.status().message());
        break;
      }
      if (!options_.record_folder.empty()) status = Record(frame->image);
      images.push_back(std::move(frame->image));
    }
    const double seconds = std::chrono::duration<double>(Clock::now() - start).count();
    std::lock_guard lock(stats_mutex_);
    stats_.patterns += static_cast<long long>(images.size());
    stats_.capture_seconds += seconds;
    if (stats_.capture_seconds > 0) {
      stats_.capture_rate_hz = static_cast<double>(stats_.patterns) / stats_.capture_seconds;
      stats_.camera_rate_hz = static_cast<double>(capture_grabs_) / stats_.capture_seconds;
    }
    if (!status.ok()) return status;
    return images;
  }

  // Frames dropped by the frame-code check and patterns that needed a re-grab.
  CaptureStats DoCaptureStats(CaptureStats counted) const override {
    std::lock_guard lock(stats_mutex_);
    counted.dropped = stats_.dropped_frames;
    counted.retried = stats_.retried_patterns;
    counted.reconnects = stats_.camera_reconnects;
    return counted;
  }

 private:
  static constexpr int kIdleQueueFrames = 8;

  int code_modulus() const { return 1 << options_.code_bits; }
  int strip_rows() const { return options_.code_rows; }

  // `top` is one frame row (kColumns) or one value per frame row above the strip (kRows).
  core::Status Show(std::span<const float> top, std::span<const float> strip,
                    PatternAxis axis = PatternAxis::kColumns) {
    const int rows_of_strip = strip.empty() ? 0 : strip_rows();
    SLTUNE_RETURN_IF_ERROR(axis == PatternAxis::kRows
                               ? projector_->ShowRows(top, column_offset_, columns_, strip, rows_of_strip)
                               : projector_->Show(top, strip, rows_of_strip));
    ++sequence_;
    std::lock_guard lock(stats_mutex_);
    ++stats_.frames_shown;
    return core::Status::Ok();
  }

  core::StatusOr<CameraFrame> Grab(bool in_capture) {
    auto frame = camera_->Grab();
    if (!frame.ok()) return frame.status();
    if (frame->image.width != format_.width || frame->image.height != format_.height)
      return core::Internal(camera_->name() + ": a frame is " + std::to_string(frame->image.width) + "x" +
                            std::to_string(frame->image.height) + "; the camera was configured for " +
                            std::to_string(format_.width) + "x" + std::to_string(format_.height));
    if (in_capture) ++capture_grabs_;
    std::lock_guard lock(stats_mutex_);
    ++stats_.frames_grabbed;
    stats_.last_sequence = frame->sequence;
    stats_.last_timestamp_ns = frame->timestamp_ns;
    stats_.camera_reconnects += frame->reconnects;
    if (in_capture && frame->discarded > 0) {
      stats_.camera_discarded_frames += frame->discarded;
      stats_.dropped_frames += frame->discarded;
      camera_discards_in_pattern_ += frame->discarded;
    }
    return frame;
  }

  std::vector<float> Uniform(float value) const {
    return std::vector<float>(static_cast<std::size_t>(projector_->width()), value);
  }

  // The strip showing frame number `number`: bit j lights cell 2j when set,
  // cell 2j + 1 when clear. Each cell lights the middle of its span only (a
  // gap against blur between neighbours).
  std::vector<float> CodeStrip(int number) const {
    std::vector<float> strip = Uniform(0.0f);
    for (int bit = 0; bit < options_.code_bits; ++bit) {
      const bool set = ((number >> bit) & 1) != 0;
      LightCell(2 * bit + (set ? 0 : 1), &strip);
    }
    return strip;
  }
  void LightCell(int cell, std::vector<float>* strip) const {
    const int span = projector_->width() / (2 * options_.code_bits);
    const int gap = span / 8;
    for (int x = cell * span + gap; x < (cell + 1) * span - gap; ++x) (*strip)[static_cast<std::size_t>(x)] = 1.0f;
  }

  // Display-to-capture latency: grabs until a black/white transition shows.
  core::Status MeasureLatency() {
    const std::vector<float> white = Uniform(1.0f), black = Uniform(0.0f);
    const std::vector<float> dark_strip = options_.code_rows > 0 ? Uniform(0.0f) : std::vector<float>{};
    const std::vector<float> white_strip = options_.code_rows > 0 ? Uniform(1.0f) : std::vector<float>{};
    const int window = options_.max_latency_frames + 4;
    // Levels first: long enough on each that any pipeline has caught up.
    double white_level = 0, black_level = 1;
    SLTUNE_RETURN_IF_ERROR(Show(white, white_strip));
    for (int i = 0; i < window; ++i) {
      auto frame = Grab(false);
      if (!frame.ok()) return frame.status();
      white_level = std::max(white_level, Mean(frame->image.pixels));
    }
    SLTUNE_RETURN_IF_ERROR(Show(black, dark_strip));
    for (int i = 0; i < window; ++i) {
      auto frame = Grab(false);
      if (!frame.ok()) return frame.status();
      black_level = std::min(black_level, Mean(frame->image.pixels));
    }
    {
      std::lock_guard lock(stats_mutex_);
      stats_.black_level = black_level;
      stats_.white_level = white_level;
    }
    if (white_level - black_level < options_.min_contrast)
      return core::FailedPrecondition(
          "rig set-up: the camera sees no flash (mean level black " + core::FormatNumber(black_level) + ", white " +
          core::FormatNumber(white_level) + ", contrast below " + core::FormatNumber(options_.min_contrast) +
          "): is it looking at the projected area, with exposure and gain high enough?");
    if (options_.latency_frames >= 0) {
      latency_ = options_.latency_frames;
    } else {
      const double middle = 0.5 * (white_level + black_level);
      std::vector<int> latencies;
      bool to_white = true;
      for (int flash = 0; flash < options_.flashes; ++flash, to_white = !to_white) {
        SLTUNE_RETURN_IF_ERROR(to_white ? Show(white, white_strip) : Show(black, dark_strip));
        int seen = -1;
        for (int i = 0; i < window && seen < 0; ++i) {
          auto frame = Grab(false);
          if (!frame.ok()) return frame.status();
          const double level = Mean(frame->image.pixels);
          if (to_white ? level > middle : level < middle) seen = i;
        }
        if (seen < 0 || seen > options_.max_latency_frames)
          return core::FailedPrecondition("rig set-up: a " + std::string(to_white ? "white" : "black") +
                                          " flash did not reach the camera within max_latency " +
                                          std::to_string(options_.max_latency_frames) + " frames");
        latencies.push_back(seen);
        // Let the transition finish before the next one.
        for (int i = 0; i < options_.settle_frames + 1; ++i) {
          auto frame = Grab(false);
          if (!frame.ok()) return frame.status();
        }
      }
      std::nth_element(latencies.begin(), latencies.begin() + latencies.size() / 2, latencies.end());
      latency_ = latencies[latencies.size() / 2];
      if (!to_white) {  // end on black, the frame the calibration starts from
        SLTUNE_RETURN_IF_ERROR(Show(black, dark_strip));
        SLTUNE_RETURN_IF_ERROR(Wait(latency_ + options_.settle_frames + 1, false));
      }
    }
    std::lock_guard lock(stats_mutex_);
    stats_.latency_frames = latency_;
    return core::Status::Ok();
  }

  core::Status Wait(int frames, bool in_capture) {
    for (int i = 0; i < frames; ++i) {
      auto frame = Grab(in_capture);
      if (!frame.ok()) return frame.status();
      if (in_capture) {
        std::lock_guard lock(stats_mutex_);
        ++stats_.frames_waited;
      }
    }
    return core::Status::Ok();
  }

  // Shows a calibration frame and grabs (after the latency and settle frames)
  // until a frame passes `accept`, which rejects frames still showing the
  // previous calibration frame (stale, or a latency that was too short).
  template <typename Accept>
  core::StatusOr<CameraFrame> ShowAndVerify(std::span<const float> top, std::span<const float> strip,
                                            const Accept& accept) {
    SLTUNE_RETURN_IF_ERROR(Show(top, strip));
    SLTUNE_RETURN_IF_ERROR(Wait(latency_ + options_.settle_frames, false));
    for (int attempt = 0; attempt <= options_.retries + kIdleQueueFrames; ++attempt) {
      auto frame = Grab(false);
      if (!frame.ok()) return frame.status();
      if (accept(frame->image)) return frame;
    }
    return core::FailedPrecondition("rig set-up: the camera did not show a frame-code calibration frame within " +
                                    std::to_string(options_.retries + kIdleQueueFrames + 1) + " frames");
  }

  // Finds the camera pixels that see each code cell: lit alone, a cell must
  // be the one clearly brightest of all cells at the pixel, and the pattern
  // area must hardly reach it (blur across the strip's edge). Every
  // calibration frame is verified to no longer show the one before it.
  core::Status CalibrateCode() {
    const int cells = 2 * options_.code_bits;
    const std::vector<float> black = Uniform(0.0f), white = Uniform(1.0f);
    // The latency phase ended on black: any frame is a good dark frame.
    auto dark = ShowAndVerify(black, black, [](const CameraImage&) { return true; });
    if (!dark.ok()) return dark.status();
    const std::vector<float>& d = dark->image.pixels;
    const std::size_t count = d.size();
    auto response_of = [&](const CameraImage& image) {
      std::vector<float> response(count);
      for (std::size_t i = 0; i < count; ++i) response[i] = image.pixels[i] - d[i];
      return response;
    };
    const double flash = stats().white_level - stats().black_level;
    auto pattern_lit = ShowAndVerify(white, black, [&](const CameraImage& image) {
      return Mean(response_of(image)) > 0.5 * flash * (1.0 - static_cast<double>(strip_rows()) / projector_->height());
    });
    if (!pattern_lit.ok()) return pattern_lit.status();
    std::vector<float> previous = response_of(pattern_lit->image);
    std::vector<std::vector<float>> responses(static_cast<std::size_t>(cells));
    for (int cell = 0; cell < cells; ++cell) {
      // Where the previous calibration frame was bright, this one must be dark.
      const float peak = *std::max_element(previous.begin(), previous.end());
      double previous_sum = 0;
      std::vector<std::size_t> region;
      for (std::size_t i = 0; i < count; ++i)
        if (previous[i] > 0.5f * peak && peak > 0) {
          region.push_back(i);
          previous_sum += previous[i];
        }
      auto no_longer_previous = [&](const CameraImage& image) {
        if (region.empty()) return true;
        double sum = 0;
        for (std::size_t i : region) sum += image.pixels[i] - d[i];
        return sum < 0.3 * previous_sum;
      };
      std::vector<float> strip = Uniform(0.0f);
      LightCell(cell, &strip);
      auto lit = ShowAndVerify(black, strip, no_longer_previous);
      if (!lit.ok()) return lit.status();
      responses[static_cast<std::size_t>(cell)] = response_of(lit->image);
      previous = responses[static_cast<std::size_t>(cell)];
    }
    float strongest = 0;
    for (const auto& response : responses)
      for (float r : response) strongest = std::max(strongest, r);
    const float threshold = std::max(static_cast<float>(options_.min_contrast), 0.3f * strongest);
    cell_of_pixel_.assign(count, -1);
    dark_ = d;
    std::vector<double> cell_sum(static_cast<std::size_t>(cells), 0.0);
    std::vector<int> cell_pixels(static_cast<std::size_t>(cells), 0);
    for (std::size_t i = 0; i < count; ++i) {
      int best = -1;
      float first = 0, second = 0;
      for (int cell = 0; cell < cells; ++cell) {
        const float r = responses[static_cast<std::size_t>(cell)][i];
        if (r > first) {
          second = first;
          first = r;
          best = cell;
        } else if (r > second) {
          second = r;
        }
      }
      const float from_pattern = pattern_lit->image.pixels[i] - d[i];
      if (best >= 0 && first > threshold && second < 0.3f * first && from_pattern < 0.1f * first) {
        cell_of_pixel_[i] = best;
        cell_sum[static_cast<std::size_t>(best)] += first;
        ++cell_pixels[static_cast<std::size_t>(best)];
      }
    }
    cell_contrast_.assign(static_cast<std::size_t>(cells), 0.0);
    int total = 0;
    for (int cell = 0; cell < cells; ++cell) {
      const int n = cell_pixels[static_cast<std::size_t>(cell)];
      if (n == 0)
        return core::FailedPrecondition(
            "rig set-up: the camera sees no pixel of frame-code cell " + std::to_string(cell) + " of " +
            std::to_string(cells) + ": the code strip (the bottom " + std::to_string(options_.code_rows) +
            " projector rows) must fall on a surface in the camera's view (or set code=0)");
      cell_contrast_[static_cast<std::size_t>(cell)] = cell_sum[static_cast<std::size_t>(cell)] / n;
      total += n;
    }
    std::lock_guard lock(stats_mutex_);
    stats_.code_pixels = total;
    return core::Status::Ok();
  }

  // The frame number a frame shows, or -1 when a bit is not clearly readable.
  int ReadCode(const CameraImage& image) const {
    const int cells = 2 * options_.code_bits;
    std::vector<double> sum(static_cast<std::size_t>(cells), 0.0);
    std::vector<int> n(static_cast<std::size_t>(cells), 0);
    for (std::size_t i = 0; i < cell_of_pixel_.size(); ++i) {
      const int cell = cell_of_pixel_[i];
      if (cell < 0) continue;
      sum[static_cast<std::size_t>(cell)] += image.pixels[i] - dark_[i];
      ++n[static_cast<std::size_t>(cell)];
    }
    int number = 0;
    for (int bit = 0; bit < options_.code_bits; ++bit) {
      const std::size_t on = static_cast<std::size_t>(2 * bit), off = on + 1;
      const double lit_if_set = sum[on] / n[on] / cell_contrast_[on];
      const double lit_if_clear = sum[off] / n[off] / cell_contrast_[off];
      const double difference = lit_if_set - lit_if_clear;  // about +1 or -1
      if (std::abs(difference) < 0.5) return -1;
      if (difference > 0) number |= 1 << bit;
    }
    return number;
  }

  core::StatusOr<CameraFrame> ShowAndGrab(std::span<const float> top, PatternAxis axis, bool verify, int budget) {
    const bool coded = verify && options_.code_rows > 0;
    const std::vector<float> strip = coded ? CodeStrip((sequence_ + 1) % code_modulus()) : std::vector<float>{};
    camera_discards_in_pattern_ = 0;
    SLTUNE_RETURN_IF_ERROR(Show(top, strip, axis));
    const int expected = static_cast<int>(sequence_ % code_modulus());
    SLTUNE_RETURN_IF_ERROR(Wait(latency_ + options_.settle_frames, true));
    int last_seen = -2;
    for (int attempt = 0; attempt <= budget; ++attempt) {
      auto frame = Grab(true);
      if (!frame.ok()) return frame.status();
      const int seen = coded ? ReadCode(frame->image) : expected;
      if (seen == expected) {
        if (attempt > 0 || camera_discards_in_pattern_ > 0) {
          std::lock_guard lock(stats_mutex_);
          ++stats_.retried_patterns;
        }
        return frame;
      }
      last_seen = seen;
      std::lock_guard lock(stats_mutex_);
      ++stats_.dropped_frames;
      ++(seen < 0 ? stats_.unreadable_frames : stats_.stale_frames);
    }
    return core::Internal("the camera did not show frame " + std::to_string(expected) + " within " +
                          std::to_string(budget + 1) + " frames after latency " + std::to_string(latency_) +
                          " + settle " + std::to_string(options_.settle_frames) + " (last read: " +
                          (last_seen < 0 ? std::string("unreadable") : "frame " + std::to_string(last_seen)) +
                          "); is the latency longer than measured, or the code strip out of view?");
  }

  core::Status Record(const CameraImage& image) {
    cv::Mat mat(image.height, image.width, CV_16UC1);
    const float full_scale = static_cast<float>((1u << image.bit_depth) - 1u);
    for (int y = 0; y < image.height; ++y)
      for (int x = 0; x < image.width; ++x)
        mat.at<std::uint16_t>(y, x) = static_cast<std::uint16_t>(
            std::lround(image.pixels[static_cast<std::size_t>(y) * image.width + x] * full_scale));
    char name[32];
    std::snprintf(name, sizeof name, "frame_%08lld.png", recorded_++);
    const std::string path = (std::filesystem::path(options_.record_folder) / name).string();
    try {
      if (!cv::imwrite(path, mat)) return core::Internal("record: cannot write '" + path + "'");
    } catch (const cv::Exception& e) {
      return core::Internal("record: writing '" + path + "': " + e.what());
    }
    return core::Status::Ok();
  }

  std::unique_ptr<Projector> projector_;
  std::unique_ptr<Camera> camera_;
  ProjectorCameraRigOptions options_;
  CameraFormat format_;
  int columns_ = 0;
  int column_offset_ = 0;
  int latency_ = 0;
  bool camera_exposure_ = false;  // the camera reports its exposure (set-up: supports_exposure)
  long long sequence_ = 0;        // frames shown; the frame code shows it modulo 2^code_bits
  long long capture_grabs_ = 0;   // grabs inside captures (the camera rate's numerator)
  long long camera_discards_in_pattern_ = 0;  // frames the camera threw away for the pattern being captured
  long long recorded_ = 0;
  std::vector<int> cell_of_pixel_;  // per camera pixel: the code cell it reads, -1 = none
  std::vector<float> dark_;         // the camera's black frame at calibration
  std::vector<double> cell_contrast_;
  mutable std::mutex stats_mutex_;
  ProjectorCameraRigStats stats_;
};

}  // namespace

core::StatusOr<std::unique_ptr<Rig>> CreateProjectorCameraRig(std::unique_ptr<Projector> projector,
                                                              std::unique_ptr<Camera> camera,
                                                              const ProjectorCameraRigOptions& options) {
  if (projector == nullptr || camera == nullptr)
    return core::InvalidArgument("a projector-camera rig needs a projector and a camera");
  SLTUNE_RETURN_IF_ERROR(options.Check());
  auto rig = std::make_unique<ProjectorCameraRig>(std::move(projector), std::move(camera), options);
  core::Status set_up = rig->SetUp();
  if (!set_up.ok()) return set_up;
  return std::unique_ptr<Rig>(std::move(rig));
}

core::StatusOr<ProjectorCameraRigStats> ProjectorCameraRigStatsOf(const Rig& rig) {
  const auto* hardware = dynamic_cast<const ProjectorCameraRig*>(&rig);
  if (hardware == nullptr)
    return core::FailedPrecondition("rig '" + rig.Describe().spec + "' is not a projector-camera rig");
  return hardware->stats();
}

}  // namespace sltune::devices::hw
