#include "rig_pool.h"

#include <algorithm>
#include <cmath>

#include "sltune/devices/sim/virtual_rig.h"

namespace sltune::server {

RigPool::RigPool(std::vector<std::string> configured, std::vector<std::string> exclusive, int max_running_virtual)
    : configured_(std::move(configured)),
      exclusive_specs_(exclusive.begin(), exclusive.end()),
      max_running_virtual_(max_running_virtual) {}

bool RigPool::IsExclusive(const std::string& spec) const {
  return !IsVirtualSpec(spec) || exclusive_specs_.count(spec) > 0;
}

std::vector<std::string> RigPool::KnownSpecs() const {
  std::vector<std::string> specs = configured_;
  for (const std::string& spec : exclusive_specs_) specs.push_back(spec);
  for (const std::string& name : devices::sim::PresetNames()) specs.push_back("sim:" + name);
  std::vector<std::string> unique;
  for (const std::string& spec : specs)
    if (std::find(unique.begin(), unique.end(), spec) == unique.end()) unique.push_back(spec);
  return unique;
}

void RigPool::Enqueue(const std::string& session_id, const std::string& spec) {
  Dequeue(session_id);
  if (IsExclusive(spec))
    exclusive_[spec].queue.push_back(session_id);
  else
    virtual_queue_.emplace_back(session_id, spec);
}

void RigPool::Dequeue(const std::string& session_id) {
  for (auto& [spec, rig] : exclusive_) std::erase(rig.queue, session_id);
  std::erase_if(virtual_queue_, [&](const auto& entry) { return entry.first == session_id; });
}

std::vector<std::string> RigPool::Grant() {
  std::vector<std::string> granted;
  for (auto& [spec, rig] : exclusive_) {
    if (!rig.holder.empty() || rig.queue.empty()) continue;
    rig.holder = rig.queue.front();
    rig.queue.pop_front();
    granted.push_back(rig.holder);
  }
  while (!virtual_queue_.empty() && static_cast<int>(virtual_running_.size()) < max_running_virtual_) {
    granted.push_back(virtual_queue_.front().first);
    virtual_running_.insert(virtual_queue_.front().first);
    virtual_queue_.pop_front();
  }
  return granted;
}

void RigPool::Release(const std::string& holder_id, const std::string& spec) {
  if (IsExclusive(spec)) {
    auto it = exclusive_.find(spec);
    if (it != exclusive_.end() && it->second.holder == holder_id) it->second.holder.clear();
  } else {
    virtual_running_.erase(holder_id);
  }
}

int RigPool::QueuePosition(const std::string& session_id) const {
  for (const auto& [spec, rig] : exclusive_) {
    auto it = std::find(rig.queue.begin(), rig.queue.end(), session_id);
    if (it != rig.queue.end()) return static_cast<int>(it - rig.queue.begin());
  }
  for (std::size_t i = 0; i < virtual_queue_.size(); ++i)
    if (virtual_queue_[i].first == session_id) return static_cast<int>(i);
  return -1;
}

std::vector<std::string> RigPool::Queued(const std::string& spec) const {
  if (IsExclusive(spec)) {
    auto it = exclusive_.find(spec);
    if (it == exclusive_.end()) return {};
    return {it->second.queue.begin(), it->second.queue.end()};
  }
  std::vector<std::string> out;
  for (const auto& [id, queued_spec] : virtual_queue_)
    if (queued_spec == spec) out.push_back(id);
  return out;
}

std::string RigPool::Holder(const std::string& spec) const {
  auto it = exclusive_.find(spec);
  return it == exclusive_.end() ? std::string() : it->second.holder;
}

bool RigPool::TryHold(const std::string& holder_id, const std::string& spec) {
  Exclusive& rig = exclusive_[spec];
  if (!rig.holder.empty() || !rig.queue.empty()) return false;
  rig.holder = holder_id;
  return true;
}

devices::Rig* RigPool::OpenedRig(const std::string& spec) const {
  auto it = exclusive_.find(spec);
  return it == exclusive_.end() ? nullptr : it->second.rig.get();
}

void RigPool::SetOpenedRig(const std::string& spec, std::unique_ptr<devices::Rig> rig) {
  exclusive_[spec].rig = std::move(rig);
}

core::StatusOr<v1::RigInfo> DescribeSpec(const std::string& spec, const devices::Rig* opened,
                                         const devices::CheckedRigSource* checked) {
  v1::RigInfo info;
  info.set_spec(spec);
  info.set_kind(spec.substr(0, spec.find(':')));
  info.set_is_virtual(RigPool::IsVirtualSpec(spec));
  info.set_simulated(RigPool::IsVirtualSpec(spec));
  if (opened) {
    const devices::RigDescription d = opened->Describe();
    info.set_kind(d.kind);
    info.set_projector_columns(d.projector_columns);
    info.set_projector_rows(d.projector_rows);
    info.set_camera_width(d.camera_width);
    info.set_camera_height(d.camera_height);
    info.set_bit_depth(d.bit_depth);
    info.set_supports_rows(d.supports_rows);
    info.set_scripted_poses(d.scripted_poses);
    info.set_supports_setup_frames(d.supports_setup_frames);
    info.set_supports_exposure(d.supports_exposure);
    info.set_simulated(d.simulated);
    return info;
  }
  if (info.is_virtual()) {
    auto parsed = devices::sim::ParseSimSpec(spec);  // sim:SCENE[?rate_hz=R]
    if (!parsed.ok()) return parsed.status();
    auto scene = checked ? devices::sim::ParseCheckedSceneFile(parsed->scene, *checked)
                         : devices::sim::LoadScene(parsed->scene);
    if (!scene.ok()) return scene.status();
    info.set_projector_columns(scene->projector.columns);
    info.set_projector_rows(scene->projector.rows);
    info.set_camera_width(scene->camera.width);
    info.set_camera_height(scene->camera.height);
    info.set_bit_depth(scene->camera.bits);
    info.set_supports_rows(true);  // the virtual rig projects both axes
    info.set_supports_setup_frames(true);  // and shows set-up frames with an exposure knob
    info.set_supports_exposure(true);
    info.set_scripted_poses(scene->scripted_poses());
  }
  return info;
}

devices::hw::RigCheckOptions ToCheckOptions(const v1::CheckRigRequest& request, const std::string& owner) {
  devices::hw::RigCheckOptions options;
  options.owner = owner;
  if (request.has_noise_frames()) options.noise_frames = request.noise_frames();
  if (request.has_stride()) options.stride = request.stride();
  if (request.has_measure_support()) options.measure_support = request.measure_support();
  return options;
}

v1::RigCheckReport ToProto(const devices::hw::RigCheckReport& report, v1::RigInfo rig) {
  v1::RigCheckReport out;
  const devices::RigDescription& d = report.description;
  rig.set_kind(d.kind);
  rig.set_projector_columns(d.projector_columns);
  rig.set_projector_rows(d.projector_rows);
  rig.set_camera_width(d.camera_width);
  rig.set_camera_height(d.camera_height);
  rig.set_bit_depth(d.bit_depth);
  *out.mutable_rig() = std::move(rig);
  out.set_capture_rate_hz(report.capture_rate_hz);
  out.set_captures(report.captures);
  out.set_seconds(report.seconds);
  out.set_latency_frames(report.latency_frames);
  out.set_dropped_frames(report.dropped_frames);
  out.set_retried_frames(report.retried_frames);
  out.set_black_level(report.black_level);
  out.set_white_level(report.white_level);
  out.set_contrast(report.contrast);
  out.set_lit_fraction(report.lit_fraction);
  out.set_saturated_fraction(report.saturated_fraction);
  out.set_noise(report.noise);
  out.set_noise_counts(report.noise_counts);
  out.set_support_measured(report.support_measured);
  out.set_truth_pixels(report.truth_pixels);
  out.set_stride(report.stride);
  out.set_column_support(report.column_support);
  out.set_jacobian_exact(report.jacobian_exact);
  out.set_support_stride(report.support_stride);
  out.set_recommended_stride(report.recommended_stride);
  for (const std::string& warning : report.warnings) out.add_warnings(warning);
  return out;
}

namespace {

void SetTotals(const devices::CaptureStats& totals, v1::Session* info) {
  info->set_capture_rate_hz(totals.rate_hz());
  info->set_dropped_frames(totals.dropped);
  info->set_retried_frames(totals.retried);
  info->set_capture_seconds(totals.seconds);
  info->set_camera_reconnects(totals.reconnects);
}

}  // namespace

CaptureAccounting::CaptureAccounting(const devices::Rig& rig, const v1::Session& prior)
    : rig_(rig), start_(rig.capture_stats()), last_(start_) {
  prior_.seconds = prior.capture_seconds();
  // The session stores the rate and the seconds; the images are their product.
  prior_.frames = std::llround(prior.capture_rate_hz() * prior.capture_seconds());
  prior_.dropped = prior.dropped_frames();
  prior_.retried = prior.retried_frames();
  prior_.reconnects = prior.camera_reconnects();
}

void CaptureAccounting::Update(v1::Session* info, v1::PhaseTimes* iteration) {
  const devices::CaptureStats now = rig_.capture_stats();
  const devices::CaptureStats run = now.Since(start_);
  devices::CaptureStats totals = prior_;
  totals.frames += run.frames;
  totals.dropped += run.dropped;
  totals.retried += run.retried;
  totals.reconnects += run.reconnects;
  totals.seconds += run.seconds;
  SetTotals(totals, info);
  if (iteration) {
    const devices::CaptureStats step = now.Since(last_);
    iteration->set_capture_rate_hz(step.rate_hz());
    iteration->set_dropped_frames(step.dropped);
    iteration->set_retried_frames(step.retried);
  }
  last_ = now;
}

}  // namespace sltune::server
