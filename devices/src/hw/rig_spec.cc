// Parsing hardware rig specs: KIND:SOURCE?key=value&key=value.
#include "sltune/devices/hw/rig_spec.h"

#include <charconv>
#include <map>
#include <optional>
#include <set>

#include "sltune/core/shown.h"

namespace sltune::devices::hw {

namespace {

// Specs come from clients: messages show a cut, escaped prefix of each part.
std::string ShownHwSpec(std::string_view spec) {
  return core::Shown(spec, core::kMaxShownRigSpecBytes);
}

// 'TEXT', shown safely. Built by appending: GCC 12 warns (-Wrestrict, a false
// positive) on "'" + std::string&& once inlined into these callers.
std::string Quoted(std::string_view text) {
  std::string out = "'";
  out += core::ShownBare(text);
  out += "'";
  return out;
}

struct Fields {
  std::string spec;
  std::map<std::string, std::string> values;

  core::Status Error(const std::string& key, const std::string& why) const {
    return core::InvalidArgument("rig spec " + ShownHwSpec(spec) + ": field '" +
                                 core::ShownBare(key) + "': " + why);
  }
  bool Has(const std::string& key) const { return values.count(key) > 0; }

  core::Status Int(const std::string& key, int lo, int hi, int* out) const {
    auto it = values.find(key);
    if (it == values.end()) return core::Status::Ok();
    int value = 0;
    const std::string& text = it->second;
    const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), value);
    if (error != std::errc() || end != text.data() + text.size())
      return Error(key, Quoted(text) + " is not an integer");
    if (value < lo || value > hi)
      return Error(key, core::ShownBare(text) + " is outside [" + std::to_string(lo) + ", " +
                            std::to_string(hi) + "]");
    *out = value;
    return core::Status::Ok();
  }
  core::Status Number(const std::string& key, double lo, double hi, double* out) const {
    auto it = values.find(key);
    if (it == values.end()) return core::Status::Ok();
    const std::string& text = it->second;
    double value = 0;
    std::size_t used = 0;
    try {
      value = std::stod(text, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used == 0 || used != text.size())
      return Error(key, Quoted(text) + " is not a number");
    if (!(value >= lo && value <= hi))
      return Error(key, core::ShownBare(text) + " is outside [" + core::FormatNumber(lo) + ", " +
                            core::FormatNumber(hi) + "]");
    *out = value;
    return core::Status::Ok();
  }
  core::Status Bool(const std::string& key, bool* out) const {
    auto it = values.find(key);
    if (it == values.end()) return core::Status::Ok();
    if (it->second == "1" || it->second == "true" || it->second == "yes") *out = true;
    else if (it->second == "0" || it->second == "false" || it->second == "no") *out = false;
    else
      return Error(key, Quoted(it->second) + " is not 0/1");
    return core::Status::Ok();
  }
};

const std::set<std::string> kDeviceKeys = {"display", "screen", "depth",   "columns",     "code",  "code_bits",
                                           "settle",  "retries", "latency", "max_latency", "flashes", "width",
                                           "height",  "format", "exposure", "gain",        "record"};
const std::set<std::string> kReplayKeys = {"columns", "rows", "bits", "loop"};
// A GenICam camera's own settings, on top of the device keys.
const std::set<std::string> kGenicamKeys = {"black_level", "trigger",      "packet_size", "packet_resend",
                                            "frame_timeout", "max_discards", "reconnect"};

std::string KeyList(const std::set<std::string>& keys) {
  std::string out;
  for (const std::string& key : keys) out += (out.empty() ? "" : ", ") + key;
  return out;
}

// gain and black_level are in the camera's units (checked against its range
// when it is opened); the rest as GenicamOptions::Check says.
core::StatusOr<HardwareRigSpec> ParseGenicamFields(const Fields& fields, HardwareRigSpec out) {
  GenicamOptions& g = out.genicam;
  for (const auto& [key, target] : {std::pair<const char*, std::optional<double>*>{"gain", &g.gain},
                                    std::pair<const char*, std::optional<double>*>{"black_level", &g.black_level}}) {
    if (!fields.Has(key)) continue;
    double value = 0;
    SLTUNE_RETURN_IF_ERROR(fields.Number(key, -1e6, 1e6, &value));
    *target = value;
  }
  if (fields.Has("trigger")) {
    const std::string& trigger = fields.values.at("trigger");
    constexpr std::string_view kHardware = "hardware:";
    if (trigger == "software") g.trigger = GenicamOptions::Trigger::kSoftware;
    else if (trigger == "free") g.trigger = GenicamOptions::Trigger::kFree;
    else if (trigger.starts_with(kHardware) && trigger.size() > kHardware.size() && trigger.size() <= 64) {
      g.trigger = GenicamOptions::Trigger::kHardware;
      g.trigger_line = trigger.substr(kHardware.size());
    } else {
      return fields.Error("trigger", Quoted(trigger) + " is not software, free or hardware:LINE (e.g. hardware:Line1)");
    }
  }
  if (fields.Has("packet_size") && fields.values.at("packet_size") != "auto")
    SLTUNE_RETURN_IF_ERROR(fields.Int("packet_size", 576, 16384, &g.packet_size));
  SLTUNE_RETURN_IF_ERROR(fields.Bool("packet_resend", &g.packet_resend));
  SLTUNE_RETURN_IF_ERROR(fields.Int("frame_timeout", 10, 60000, &g.frame_timeout_ms));
  SLTUNE_RETURN_IF_ERROR(fields.Int("max_discards", 0, 100, &g.max_discards));
  SLTUNE_RETURN_IF_ERROR(fields.Number("reconnect", 0, 3600, &g.reconnect_s));
  if (core::Status checked = g.Check(); !checked.ok())
    return core::InvalidArgument("rig spec " + ShownHwSpec(fields.spec) + ": " + checked.message());
  return out;
}

}  // namespace

core::StatusOr<HardwareRigSpec> ParseHardwareRigSpec(std::string_view spec_view) {
  const std::string spec(spec_view);
  HardwareRigSpec out;
  const std::size_t colon = spec.find(':');
  if (colon == std::string::npos)
    return core::InvalidArgument("rig spec " + ShownHwSpec(spec) +
                                 " has no KIND: prefix (libcamera:, v4l2:, genicam:, replay:)");
  out.kind = spec.substr(0, colon);
  if (out.kind != "libcamera" && out.kind != "v4l2" && out.kind != "genicam" && out.kind != "replay")
    return core::InvalidArgument("rig spec " + ShownHwSpec(spec) + ": kind '" +
                                 core::ShownBare(out.kind) +
                                 "' is not a hardware rig (libcamera, v4l2, genicam, replay)");
  const std::size_t question = spec.find('?', colon + 1);
  out.source = spec.substr(colon + 1, question == std::string::npos ? std::string::npos : question - colon - 1);
  if (out.source.empty())
    return core::InvalidArgument(
        "rig spec " + ShownHwSpec(spec) + " names no " +
        (out.kind == "libcamera" ? std::string("camera (libcamera:ID or libcamera:INDEX)")
         : out.kind == "v4l2"    ? std::string("device (v4l2:/dev/videoN or v4l2:N)")
         : out.kind == "genicam" ? std::string("camera (genicam:DEVICE_ID, as `sltune rigs --discover` lists it)")
                                 : std::string("folder (replay:FOLDER)")));
  Fields fields{spec, {}};
  std::set<std::string> allowed = out.kind == "replay" ? kReplayKeys : kDeviceKeys;
  if (out.kind == "genicam") allowed.insert(kGenicamKeys.begin(), kGenicamKeys.end());
  if (question != std::string::npos) {
    std::string_view query = std::string_view(spec).substr(question + 1);
    while (!query.empty()) {
      const std::size_t amp = query.find('&');
      const std::string_view item = query.substr(0, amp);
      query = amp == std::string_view::npos ? std::string_view() : query.substr(amp + 1);
      if (item.empty()) continue;
      const std::size_t eq = item.find('=');
      const std::string key(item.substr(0, eq));
      if (eq == std::string_view::npos || eq + 1 == item.size())
        return fields.Error(key, "has no value (write " + key + "=VALUE)");
      if (allowed.count(key) == 0)
        return fields.Error(key, "unknown for " + out.kind + " rigs (known: " + KeyList(allowed) + ")");
      if (fields.Has(key)) return fields.Error(key, "given twice");
      fields.values[key] = std::string(item.substr(eq + 1));
    }
  }
  SLTUNE_RETURN_IF_ERROR(fields.Int("columns", core::kMinColumns, core::kMaxColumns, &out.rig.columns));
  if (out.kind == "replay") {
    out.rig.columns = out.rig.columns == 0 ? 1024 : out.rig.columns;
    out.replay_rows = 768;
    SLTUNE_RETURN_IF_ERROR(fields.Int("rows", 1, 65536, &out.replay_rows));
    SLTUNE_RETURN_IF_ERROR(fields.Int("bits", 1, 16, &out.replay.bit_depth));
    SLTUNE_RETURN_IF_ERROR(fields.Bool("loop", &out.replay.loop));
    return out;
  }
  out.rig.spec = spec;
  out.rig.kind = out.kind;
  if (fields.Has("display")) out.projector.display = fields.values.at("display");
  if (fields.Has("screen")) {
    auto rect = ScreenRect::Parse(fields.values.at("screen"));
    if (!rect.ok()) return fields.Error("screen", rect.status().message());
    out.projector.screen = *rect;
  }
  SLTUNE_RETURN_IF_ERROR(fields.Int("depth", 8, 10, &out.projector.bit_depth));
  if (out.projector.bit_depth != 8 && out.projector.bit_depth != 10)
    return fields.Error("depth", "must be 8 or 10");
  SLTUNE_RETURN_IF_ERROR(fields.Int("code", 0, 512, &out.rig.code_rows));
  SLTUNE_RETURN_IF_ERROR(fields.Int("code_bits", 2, 16, &out.rig.code_bits));
  SLTUNE_RETURN_IF_ERROR(fields.Int("settle", 0, 30, &out.rig.settle_frames));
  SLTUNE_RETURN_IF_ERROR(fields.Int("retries", 0, 100, &out.rig.retries));
  if (fields.Has("latency") && fields.values.at("latency") == "auto") {
    out.rig.latency_frames = -1;
  } else {
    SLTUNE_RETURN_IF_ERROR(fields.Int("latency", 0, 60, &out.rig.latency_frames));
  }
  SLTUNE_RETURN_IF_ERROR(fields.Int("max_latency", 1, 120, &out.rig.max_latency_frames));
  SLTUNE_RETURN_IF_ERROR(fields.Int("flashes", 1, 15, &out.rig.flashes));
  if (out.rig.flashes % 2 == 0) return fields.Error("flashes", "must be odd (the latency is their median)");
  SLTUNE_RETURN_IF_ERROR(fields.Int("width", 1, 16384, &out.camera.width));
  SLTUNE_RETURN_IF_ERROR(fields.Int("height", 1, 16384, &out.camera.height));
  if ((out.camera.width == 0) != (out.camera.height == 0))
    return fields.Error(out.camera.width == 0 ? "width" : "height", "width and height go together");
  if (fields.Has("format")) out.camera.pixel_format = fields.values.at("format");
  SLTUNE_RETURN_IF_ERROR(fields.Number("exposure", 1, 10e6, &out.camera.exposure_us));
  if (fields.Has("record")) out.rig.record_folder = fields.values.at("record");
  if (out.kind == "genicam") return ParseGenicamFields(fields, std::move(out));
  SLTUNE_RETURN_IF_ERROR(fields.Number("gain", 0.01, 1000, &out.camera.gain));
  return out;
}

}  // namespace sltune::devices::hw
