// Setting a rig up (rig_operations_impl.h): ShowOnRig holds a rig with a
// set-up frame shown, PreviewRig grabs one frame (under a show of the rig
// when one holds it), RigExposure reads, sets or finds the camera's exposure.
// The computations are the device layer's and core's (setup_frame.h,
// frame_stats.h, exposure_search.h, setup_preview.h); this file wires them.
#include <optional>

#include "rig_operations_impl.h"
#include "shown.h"
#include "sltune/core/frame_stats.h"
#include "sltune/core/setup_limits.h"
#include "sltune/devices/exposure_search.h"
#include "sltune/devices/setup_frame.h"
#include "sltune/devices/setup_preview.h"

namespace sltune::server {
namespace {

// The API's frame as the device layer's (request_checks.cc checked the kind;
// the rig checks the rest against its projector).
devices::SetupFrame FrameOfRequest(const v1::SetupFrame& f) {
  devices::SetupFrame frame;
  switch (f.kind()) {
    case v1::SETUP_FRAME_KIND_BLACK: frame.kind = devices::SetupFrameKind::kBlack; break;
    case v1::SETUP_FRAME_KIND_GRAY: frame.kind = devices::SetupFrameKind::kGray; break;
    case v1::SETUP_FRAME_KIND_CHECKER: frame.kind = devices::SetupFrameKind::kChecker; break;
    case v1::SETUP_FRAME_KIND_COLUMNS: frame.kind = devices::SetupFrameKind::kColumns; break;
    case v1::SETUP_FRAME_KIND_ROWS: frame.kind = devices::SetupFrameKind::kRows; break;
    case v1::SETUP_FRAME_KIND_PATTERN: frame.kind = devices::SetupFrameKind::kPattern; break;
    default: frame.kind = devices::SetupFrameKind::kWhite; break;  // unset = white
  }
  frame.level = f.level();
  frame.square = f.square() == 0 ? core::kDefaultCheckerSquare : f.square();
  frame.stripes = f.stripes();
  frame.pattern.assign(f.pattern().begin(), f.pattern().end());
  return frame;
}

v1::RigInfo InfoOf(RigLender& lender, const std::string& spec, const devices::Rig& rig) {
  auto info = DescribeSpec(spec, &rig);
  v1::RigInfo out;
  if (info.ok()) out = lender.WithState(*info);
  return out;
}

}  // namespace

std::shared_ptr<RigOperationsImpl::ActiveShow> RigOperationsImpl::ShowOf(const std::string& spec) const {
  MutexLock lock(shows_mutex_);
  auto it = shows_.find(spec);
  return it == shows_.end() ? nullptr : it->second;
}

core::Status RigOperationsImpl::ShowOnRig(const v1::ShowOnRigRequest& request, const ShowSink& emit,
                                          const std::function<bool(double seconds)>& wait_for_stop) {
  const std::string& spec = request.rig();
  const double timeout_s = request.timeout_s() == 0.0 ? core::kDefaultShowTimeoutS : request.timeout_s();
  const devices::SetupFrame frame = FrameOfRequest(request.frame());
  auto held = lender_.Hold(spec, "rig-show");  // released and let go on every path out
  if (!held.ok()) return held.status();
  SLTUNE_RETURN_IF_ERROR(held->Acquire());
  if (core::Status shown = held->rig().Show(held->owner(), frame); !shown.ok())
    return WithPrefix(shown, RigPrefix(spec));

  auto show = std::make_shared<ActiveShow>();
  show->owner = held->owner();
  show->rig = &held->rig();
  show->frame = frame.ToString();
  {
    MutexLock lock(shows_mutex_);
    shows_[spec] = show;
  }
  // Unregistered before the rig is released, and only between grabs.
  struct Unregister {
    RigOperationsImpl* self;
    const std::string& spec;
    const std::shared_ptr<ActiveShow>& show;
    ~Unregister() {
      {
        MutexLock lock(self->shows_mutex_);
        auto it = self->shows_.find(spec);
        if (it != self->shows_.end() && it->second == show) self->shows_.erase(it);
      }
      MutexLock grab(show->grab);  // a preview grabbing under the show finishes first
    }
  };
  bool stopped = false;
  {
    Unregister unregister{this, spec, show};
    v1::ShowOnRigEvent event;
    *event.mutable_rig() = InfoOf(lender_, spec, held->rig());
    event.set_holder(held->owner());
    event.set_frame(show->frame);
    event.set_timeout_s(timeout_s);
    emit(event);
    stopped = wait_for_stop(timeout_s);
  }
  held->Return();
  if (!stopped) {
    v1::ShowOnRigEvent last;
    last.set_holder(show->owner);
    last.set_frame(show->frame);
    last.set_timeout_s(timeout_s);
    last.set_ended(true);
    emit(last);
  }
  return core::Status::Ok();
}

core::StatusOr<v1::PreviewRigResponse> RigOperationsImpl::PreviewRig(const v1::PreviewRigRequest& request) {
  const std::string& spec = request.rig();
  v1::PreviewRigResponse response;
  std::optional<core::StatusOr<devices::CameraImage>> image;
  // Under a show of this rig: what it shows, with its hold.
  if (auto show = ShowOf(spec)) {
    MutexLock grab(show->grab);
    if (ShowOf(spec) == show) {  // it may have ended while this waited
      image = show->rig->Grab(show->owner);
      response.set_shown(show->frame + ", shown by " + HolderInWords(show->owner));
      *response.mutable_rig() = InfoOf(lender_, spec, *show->rig);
    }
  }
  if (!image) {
    const devices::SetupFrame frame = FrameOfRequest(request.frame());
    auto held = lender_.Hold(spec, "rig-preview");
    if (!held.ok()) return held.status();
    SLTUNE_RETURN_IF_ERROR(held->Acquire());
    if (core::Status shown = held->rig().Show(held->owner(), frame); !shown.ok())
      return WithPrefix(shown, RigPrefix(spec));
    image = held->rig().Grab(held->owner());
    response.set_shown(frame.ToString() + ", shown for this preview");
    *response.mutable_rig() = InfoOf(lender_, spec, held->rig());
  }
  if (!image->ok()) return WithPrefix(image->status(), RigPrefix(spec));
  const devices::CameraImage& frame = **image;
  auto stats = core::ComputeFrameStats(frame.width, frame.height, frame.bit_depth, frame.pixels);
  if (!stats.ok()) return WithPrefix(stats.status(), RigPrefix(spec));
  response.set_width(frame.width);
  response.set_height(frame.height);
  response.set_bit_depth(frame.bit_depth);
  if (!request.without_png()) {
    auto png = devices::PreviewPng(frame);
    if (!png.ok()) return WithPrefix(png.status(), RigPrefix(spec));
    response.set_png(std::move(*png));
  }
  response.mutable_histogram()->Assign(stats->histogram.begin(), stats->histogram.end());
  response.set_black_level(stats->black_level);
  response.set_white_level(stats->white_level);
  response.set_saturated_fraction(stats->saturated_fraction);
  response.set_lit_fraction(stats->lit_fraction);
  response.set_focus(stats->focus);
  response.set_mean(stats->mean);
  response.set_invalid_pixels(stats->invalid_pixels);
  return response;
}

core::StatusOr<v1::RigExposureResponse> RigOperationsImpl::RigExposure(const v1::RigExposureRequest& request) {
  const std::string& spec = request.rig();
  auto held = lender_.Hold(spec, "rig-exposure");  // released and let go on every path out
  if (!held.ok()) return held.status();
  SLTUNE_RETURN_IF_ERROR(held->Acquire());
  devices::Rig& rig = held->rig();
  v1::RigExposureResponse response;
  devices::ExposureSetting setting;
  if (request.find()) {
    devices::ExposureSearchOptions options;
    if (request.has_max_steps()) options.max_steps = request.max_steps();
    auto found = devices::FindExposure(rig, held->owner(), options);
    if (!found.ok()) return WithPrefix(found.status(), RigPrefix(spec));
    setting = found->setting;
    response.set_white_level(found->stats.white_level);
    response.set_saturated_fraction(found->stats.saturated_fraction);
    for (const devices::ExposureStep& step : found->steps) {
      v1::ExposureStep* out = response.add_steps();
      out->set_exposure_us(step.exposure_us);
      out->set_white_level(step.white_level);
      out->set_saturated_fraction(step.saturated_fraction);
    }
  } else {
    if (request.has_exposure_us()) {
      if (core::Status set = rig.SetExposure(held->owner(), request.exposure_us()); !set.ok())
        return WithPrefix(set, RigPrefix(spec));
    }
    auto now = rig.Exposure(held->owner());
    if (!now.ok()) return WithPrefix(now.status(), RigPrefix(spec));
    setting = *now;
  }
  response.set_exposure_us(setting.value_us);
  response.set_min_us(setting.min_us);
  response.set_max_us(setting.max_us);
  response.set_keep(setting.keep);
  *response.mutable_rig() = InfoOf(lender_, spec, rig);
  return response;
}

}  // namespace sltune::server
