// libcamera cameras (Debian's 0.0.3 API: StreamRoles is a vector, no
// orientation API). One stream, preferring raw mono, then raw Bayer (binned
// 2 x 2 to luminance: linear and at the sensor's bit depth), then the Y plane
// of YUV, then RGB; manual exposure and gain with AE and AWB off where the
// camera has those controls. Frames arrive on libcamera's thread and are
// handed to Grab() through a queue.
#include <sys/mman.h>

#include <libcamera/libcamera.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <condition_variable>
#include <cstdlib>
#include <deque>
#include <map>
#include <mutex>

#include "libcamera_manager.h"
#include "sltune/core/format_number.h"
#include "sltune/devices/hw/camera.h"
#include "sltune/devices/hw/raw_formats.h"

namespace sltune::devices::hw {

namespace internal {

core::StatusOr<libcamera::CameraManager*> LibcameraManager() {
  struct Holder {
    Holder() {
      // libcamera logs every pipeline probe at INFO to stderr; keep errors only
      // unless the user asked for more (the variable is read once, here).
      setenv("LIBCAMERA_LOG_LEVELS", "*:ERROR", /*overwrite=*/0);
      manager = std::make_unique<libcamera::CameraManager>();
      start_result = manager->start();
    }
    ~Holder() {
      if (start_result == 0) manager->stop();
    }
    std::unique_ptr<libcamera::CameraManager> manager;
    int start_result = 0;
  };
  static Holder holder;  // thread-safe once-only construction
  if (holder.start_result != 0)
    return core::FailedPrecondition("libcamera: the camera manager did not start (error " +
                                    std::to_string(holder.start_result) + ")");
  return holder.manager.get();
}

}  // namespace internal

namespace {

// The format sltune knows by this libcamera pixel format (by name), or null.
const RawFormatInfo* FindFormat(const libcamera::PixelFormat& format) {
  const std::string name = format.toString();
  for (const RawFormatInfo& info : RawFormats())
    if (info.name == name) return &info;
  return nullptr;
}

std::string JoinOrNone(const std::vector<std::string>& items) {
  if (items.empty()) return "none";
  std::string out;
  for (const std::string& item : items) out += (out.empty() ? "'" : ", '") + item + "'";
  return out;
}

struct MappedPlane {
  void* address = MAP_FAILED;
  std::size_t length = 0;
  const std::uint8_t* data = nullptr;  // address + the plane's offset
};

class LibcameraCamera final : public Camera {
 public:
  explicit LibcameraCamera(std::shared_ptr<libcamera::Camera> camera) : camera_(std::move(camera)) {}

  ~LibcameraCamera() override {
    if (running_) (void)Stop();
    ReleaseBuffers();
    camera_->release();
  }

  std::string name() const override { return "libcamera:" + camera_->id(); }

  core::Status Configure(const CameraSettings& settings) override {
    if (running_) return core::FailedPrecondition(name() + ": stop the camera before configuring it");
    ReleaseBuffers();
    started_before_ = false;
    settings_ = settings;
    format_ = CameraFormat{};
    // The raw role first: on mono and Bayer sensors it is the linear data.
    std::unique_ptr<libcamera::CameraConfiguration> config;
    for (libcamera::StreamRole role : {libcamera::StreamRole::Raw, libcamera::StreamRole::StillCapture,
                                       libcamera::StreamRole::Viewfinder}) {
      config = camera_->generateConfiguration({role});
      if (config != nullptr && !config->empty()) break;
    }
    if (config == nullptr || config->empty()) return core::FailedPrecondition(name() + ": offers no stream");
    libcamera::StreamConfiguration& stream_config = config->at(0);
    const std::vector<libcamera::PixelFormat> offered = stream_config.formats().pixelformats();
    const RawFormatInfo* chosen = nullptr;
    if (!settings.pixel_format.empty()) {
      const libcamera::PixelFormat wanted = libcamera::PixelFormat::fromString(settings.pixel_format);
      chosen = FindFormat(wanted);
      if (chosen == nullptr)
        return core::InvalidArgument(name() + ": format '" + settings.pixel_format +
                                     "' is not one sltune can turn into luminance");
    } else {
      for (const RawFormatInfo& info : RawFormats()) {
        for (const libcamera::PixelFormat& format : offered)
          if (format.toString() == info.name) chosen = &info;
        if (chosen != nullptr) break;
      }
      if (chosen == nullptr) {
        std::vector<std::string> names;
        for (const auto& f : offered) names.push_back(f.toString());
        return core::FailedPrecondition(name() + ": none of its formats gives luminance (offered: " +
                                        JoinOrNone(names) + ")");
      }
    }
    stream_config.pixelFormat = libcamera::PixelFormat::fromString(chosen->name);
    if (settings.width > 0 && settings.height > 0)
      stream_config.size = libcamera::Size(static_cast<unsigned>(settings.width), static_cast<unsigned>(settings.height));
    const libcamera::CameraConfiguration::Status validation = config->validate();
    if (validation == libcamera::CameraConfiguration::Invalid)
      return core::InvalidArgument(name() + ": the configuration " + stream_config.toString() + " is invalid");
    if (validation == libcamera::CameraConfiguration::Adjusted)
      format_.notes.push_back("configuration adjusted by the camera to " + stream_config.toString());
    info_ = FindFormat(stream_config.pixelFormat);
    if (info_ == nullptr)
      return core::FailedPrecondition(name() + ": the camera changed the format to " +
                                      stream_config.pixelFormat.toString() + ", which gives no luminance");
    if (camera_->configure(config.get()) != 0)
      return core::Internal(name() + ": configure(" + stream_config.toString() + ") failed");
    stream_ = stream_config.stream();
    frame_width_ = static_cast<int>(stream_config.size.width);
    frame_height_ = static_cast<int>(stream_config.size.height);
    stride_ = stream_config.stride;
    SLTUNE_RETURN_IF_ERROR(AllocateBuffers());
    format_.width = info_->bayer ? frame_width_ / 2 : frame_width_;
    format_.height = info_->bayer ? frame_height_ / 2 : frame_height_;
    format_.bit_depth = info_->bit_depth;
    format_.pixel_format = info_->name;
    if (info_->bayer) format_.notes.push_back("Bayer raw: luminance is the mean of each 2 x 2 cell (half resolution)");
    if (!info_->linear)
      format_.notes.push_back("processed " + format_.pixel_format + ": luminance as the ISP encodes it (gamma)");
    return core::Status::Ok();
  }

  CameraFormat format() const override { return format_; }

  core::Status Start() override {
    if (stream_ == nullptr) return core::FailedPrecondition(name() + ": configure the camera before starting it");
    if (running_) return core::Status::Ok();
    libcamera::ControlList controls(camera_->controls());
    SetControls(controls, /*note=*/!started_before_);
    started_before_ = true;
    {
      std::lock_guard lock(mutex_);
      completed_.clear();
    }
    camera_->requestCompleted.connect(this, &LibcameraCamera::OnRequestCompleted);
    if (camera_->start(&controls) != 0) {
      camera_->requestCompleted.disconnect(this);
      return core::Internal(name() + ": start failed");
    }
    running_ = true;
    for (std::unique_ptr<libcamera::Request>& request : requests_) {
      request->reuse(libcamera::Request::ReuseBuffers);  // after a Stop() they are cancelled
      SetControls(request->controls(), false);
      if (camera_->queueRequest(request.get()) != 0) {
        (void)Stop();
        return core::Internal(name() + ": queueing a capture request failed");
      }
    }
    return core::Status::Ok();
  }

  core::StatusOr<CameraFrame> Grab() override {
    if (!running_) return core::FailedPrecondition(name() + ": start the camera before grabbing");
    libcamera::Request* request = nullptr;
    {
      std::unique_lock lock(mutex_);
      // A generous bound for a device that stopped delivering (unplugged, stalled
      // pipeline): far longer than any exposure sltune would use.
      if (!ready_.wait_for(lock, std::chrono::seconds(10), [&] { return !completed_.empty(); }))
        return core::Internal(name() + ": no frame within 10 s (camera stalled or unplugged?)");
      request = completed_.front();
      completed_.pop_front();
    }
    libcamera::FrameBuffer* buffer = request->findBuffer(stream_);
    CameraFrame frame;
    core::Status converted = core::Status::Ok();
    if (buffer == nullptr || buffer->metadata().status != libcamera::FrameMetadata::FrameSuccess) {
      converted = core::Internal(name() + ": the camera reported a failed frame");
    } else {
      frame.sequence = buffer->metadata().sequence;
      frame.timestamp_ns = static_cast<std::int64_t>(buffer->metadata().timestamp);
      converted = Convert(buffer, &frame.image);
    }
    request->reuse(libcamera::Request::ReuseBuffers);
    // After SetExposureUs every request carries the new controls once more.
    if (requeue_controls_ > 0) {
      SetControls(request->controls(), false);
      --requeue_controls_;
    }
    if (camera_->queueRequest(request) != 0) return core::Internal(name() + ": re-queueing a request failed");
    if (!converted.ok()) return converted;
    // Frames of requests queued before an exposure change are not handed out.
    if (stale_frames_ > 0) {
      --stale_frames_;
      return Grab();
    }
    return frame;
  }

  // ExposureTime (microseconds): the range of the camera's ControlInfo; the
  // value the one set, or the control's default while auto exposure runs.
  core::StatusOr<CameraControlRange> exposure_us() const override {
    const libcamera::ControlInfoMap& controls = camera_->controls();
    auto it = controls.find(libcamera::controls::ExposureTime.id());
    if (it == controls.end()) return core::FailedPrecondition(name() + ": the camera has no ExposureTime control");
    const libcamera::ControlInfo& info = it->second;
    CameraControlRange range;
    range.min = info.min().get<std::int32_t>();
    range.max = info.max().get<std::int32_t>();
    range.value = settings_.exposure_us > 0 ? settings_.exposure_us
                                            : static_cast<double>(info.def().get<std::int32_t>());
    return range;
  }
  core::Status SetExposureUs(double value_us) override {
    auto range = exposure_us();
    if (!range.ok()) return range.status();
    if (!(value_us >= range->min && value_us <= range->max))
      return core::InvalidArgument(name() + ": exposure_us must be in [" + core::FormatNumber(range->min) + ", " +
                                   core::FormatNumber(range->max) + "] (ExposureTime's range), got " +
                                   core::FormatNumber(value_us));
    settings_.exposure_us = value_us;  // AeEnable off with it (SetControls)
    if (running_) {
      requeue_controls_ = static_cast<int>(requests_.size());
      stale_frames_ = static_cast<int>(requests_.size());
    }
    return core::Status::Ok();
  }

  core::Status Stop() override {
    if (!running_) return core::Status::Ok();
    const int result = camera_->stop();  // completes (cancels) every queued request
    camera_->requestCompleted.disconnect(this);
    running_ = false;
    std::lock_guard lock(mutex_);
    completed_.clear();
    if (result != 0) return core::Internal(name() + ": stop failed");
    return core::Status::Ok();
  }

 private:
  bool Supports(const libcamera::ControlId& id) const { return camera_->controls().count(id.id()) > 0; }

  void SetControls(libcamera::ControlList& controls, bool note) {
    auto missing = [&](const char* what) {
      if (note) format_.notes.push_back(std::string(what) + ": not supported by this camera");
    };
    if (settings_.exposure_us > 0 || settings_.gain > 0) {
      if (Supports(libcamera::controls::AeEnable)) controls.set(libcamera::controls::AeEnable, false);
      else missing("AeEnable");
    }
    if (settings_.exposure_us > 0) {
      if (Supports(libcamera::controls::ExposureTime))
        controls.set(libcamera::controls::ExposureTime, static_cast<std::int32_t>(settings_.exposure_us));
      else missing("ExposureTime");
    }
    if (settings_.gain > 0) {
      if (Supports(libcamera::controls::AnalogueGain))
        controls.set(libcamera::controls::AnalogueGain, static_cast<float>(settings_.gain));
      else missing("AnalogueGain");
    }
    // White balance changes the colour gains frame to frame: off where it exists.
    if (Supports(libcamera::controls::AwbEnable)) controls.set(libcamera::controls::AwbEnable, false);
  }

  void OnRequestCompleted(libcamera::Request* request) {
    if (request->status() == libcamera::Request::RequestCancelled) return;
    {
      std::lock_guard lock(mutex_);
      completed_.push_back(request);
    }
    ready_.notify_one();
  }

  core::Status AllocateBuffers() {
    allocator_ = std::make_unique<libcamera::FrameBufferAllocator>(camera_);
    if (allocator_->allocate(stream_) < 0) return core::Internal(name() + ": allocating frame buffers failed");
    for (const std::unique_ptr<libcamera::FrameBuffer>& buffer : allocator_->buffers(stream_)) {
      std::vector<MappedPlane>& planes = mapped_[buffer.get()];
      for (const libcamera::FrameBuffer::Plane& plane : buffer->planes()) {
        MappedPlane mapped;
        mapped.length = plane.offset + plane.length;
        mapped.address = mmap(nullptr, mapped.length, PROT_READ, MAP_SHARED, plane.fd.get(), 0);
        if (mapped.address == MAP_FAILED) return core::Internal(name() + ": mapping a frame buffer failed");
        mapped.data = static_cast<const std::uint8_t*>(mapped.address) + plane.offset;
        planes.push_back(mapped);
      }
      std::unique_ptr<libcamera::Request> request = camera_->createRequest();
      if (request == nullptr || request->addBuffer(stream_, buffer.get()) != 0)
        return core::Internal(name() + ": creating a capture request failed");
      requests_.push_back(std::move(request));
    }
    return core::Status::Ok();
  }

  void ReleaseBuffers() {
    requests_.clear();
    for (auto& [buffer, planes] : mapped_)
      for (MappedPlane& plane : planes)
        if (plane.address != MAP_FAILED) munmap(plane.address, plane.length);
    mapped_.clear();
    if (allocator_ != nullptr && stream_ != nullptr) allocator_->free(stream_);
    allocator_.reset();
    stream_ = nullptr;
  }

  core::Status Convert(const libcamera::FrameBuffer* buffer, CameraImage* image) const {
    const auto found = mapped_.find(buffer);
    if (found == mapped_.end() || found->second.empty()) return core::Internal(name() + ": unknown frame buffer");
    const MappedPlane& plane = found->second[0];
    const std::size_t offset = static_cast<std::size_t>(plane.data - static_cast<const std::uint8_t*>(plane.address));
    auto converted = RawToLuminance(std::span<const std::uint8_t>(plane.data, plane.length - offset), info_->name,
                                    frame_width_, frame_height_, static_cast<int>(stride_));
    if (!converted.ok()) return converted.status();
    *image = std::move(*converted);
    return core::Status::Ok();
  }

  std::shared_ptr<libcamera::Camera> camera_;
  CameraSettings settings_;
  int requeue_controls_ = 0;  // requests still to be given the controls again (an exposure change)
  int stale_frames_ = 0;      // frames still to drop: queued before an exposure change
  CameraFormat format_;
  const RawFormatInfo* info_ = nullptr;
  libcamera::Stream* stream_ = nullptr;
  int frame_width_ = 0, frame_height_ = 0;
  unsigned stride_ = 0;
  std::unique_ptr<libcamera::FrameBufferAllocator> allocator_;
  std::map<const libcamera::FrameBuffer*, std::vector<MappedPlane>> mapped_;
  std::vector<std::unique_ptr<libcamera::Request>> requests_;
  bool running_ = false;
  bool started_before_ = false;  // notes about unsupported controls are made once
  std::mutex mutex_;
  std::condition_variable ready_;
  std::deque<libcamera::Request*> completed_;
};

}  // namespace

core::StatusOr<std::vector<std::string>> ListLibcameraCameras() {
  auto manager = internal::LibcameraManager();
  if (!manager.ok()) return manager.status();
  std::vector<std::string> ids;
  for (const std::shared_ptr<libcamera::Camera>& camera : (*manager)->cameras()) ids.push_back(camera->id());
  return ids;
}

core::StatusOr<std::unique_ptr<Camera>> OpenLibcameraCamera(const std::string& id) {
  if (id.empty()) return core::InvalidArgument("libcamera: no camera named (libcamera:ID or libcamera:INDEX)");
  auto manager = internal::LibcameraManager();
  if (!manager.ok()) return manager.status();
  const std::vector<std::shared_ptr<libcamera::Camera>> cameras = (*manager)->cameras();
  std::shared_ptr<libcamera::Camera> camera = (*manager)->get(id);
  if (camera == nullptr && std::all_of(id.begin(), id.end(), [](unsigned char c) { return std::isdigit(c); }) &&
      id.size() < 6) {
    const std::size_t index = std::stoul(id);
    if (index < cameras.size()) camera = cameras[index];
  }
  if (camera == nullptr) {
    std::vector<std::string> ids;
    for (const auto& c : cameras) ids.push_back(c->id());
    return core::NotFound("libcamera: no camera with id '" + id + "' (found: " + JoinOrNone(ids) + ")");
  }
  if (camera->acquire() != 0)
    return core::FailedPrecondition("libcamera: camera '" + camera->id() + "' is in use (by another process?)");
  return std::unique_ptr<Camera>(new LibcameraCamera(std::move(camera)));
}

}  // namespace sltune::devices::hw
