// The replay camera: a folder of PNG images, one frame per file, in name order.
// The folder is opened once as a directory; it is listed and its files are
// opened through that descriptor (openat, O_NOFOLLOW), each checked with fstat
// and read at most kMaxReplayImageBytes, so what the daemon checked is what
// is read (docs/daemon.md, "What a client may name").
#include <dirent.h>
#include <fcntl.h>
#include <sys/stat.h>

#include <algorithm>
#include <cstring>
#include <opencv2/imgcodecs.hpp>

#include "opencv_frames.h"
#include "sltune/core/shown.h"
#include "sltune/devices/checked_files.h"
#include "sltune/devices/hw/camera.h"

namespace sltune::devices::hw {

namespace {

std::string ShownFolder(const std::string& folder) {
  return core::Shown(folder, core::kMaxShownRigSpecBytes);
}

class ReplayCamera final : public Camera {
 public:
  ReplayCamera(UniqueFd dir, std::string folder, std::vector<std::string> files,
               ReplayOptions options)
      : dir_(std::move(dir)),
        folder_(std::move(folder)),
        shown_(ShownFolder(folder_)),
        files_(std::move(files)),
        options_(options) {}

  std::string name() const override { return "replay:" + folder_; }

  core::Status Configure(const CameraSettings& settings) override {
    auto first = Read(0);
    if (!first.ok()) return first.status();
    if ((settings.width != 0 && settings.width != first->width) ||
        (settings.height != 0 && settings.height != first->height))
      return core::InvalidArgument(
          "replay camera: the images in " + shown_ + " are " + std::to_string(first->width) + "x" +
          std::to_string(first->height) + ", not " + std::to_string(settings.width) + "x" +
          std::to_string(settings.height));
    format_.width = first->width;
    format_.height = first->height;
    format_.bit_depth = first->bit_depth;
    format_.pixel_format = "PNG";
    if (settings.exposure_us > 0 || settings.gain > 0) format_.notes.push_back("exposure/gain: not applicable");
    return core::Status::Ok();
  }
  CameraFormat format() const override { return format_; }
  core::Status Start() override { return core::Status::Ok(); }
  core::StatusOr<CameraFrame> Grab() override {
    if (next_ >= files_.size()) {
      if (!options_.loop)
        return core::OutOfRange("replay camera: all " + std::to_string(files_.size()) +
                                " images of " + shown_ +
                                " have been replayed (loop=1 starts again)");
      next_ = 0;
    }
    auto image = Read(next_);
    if (!image.ok()) return image.status();
    if (format_.width != 0 && (image->width != format_.width || image->height != format_.height))
      return core::InvalidArgument("replay camera: " + files_[next_] + " is " + std::to_string(image->width) + "x" +
                                   std::to_string(image->height) + "; the first image is " +
                                   std::to_string(format_.width) + "x" + std::to_string(format_.height));
    CameraFrame frame;
    frame.image = std::move(*image);
    frame.sequence = sequence_++;
    ++next_;
    return frame;
  }
  core::Status Stop() override { return core::Status::Ok(); }

 private:
  core::StatusOr<CameraImage> Read(std::size_t index) const {
    const std::string& name = files_[index];
    // O_NOFOLLOW: a symlink swapped in for a listed file is not followed out.
    CheckedFile file =
        ReadOpenFile(UniqueFd(::openat(dir_.get(), name.c_str(),
                                       O_RDONLY | O_NOFOLLOW | O_NONBLOCK | O_CLOEXEC | O_NOCTTY)),
                     kMaxReplayImageBytes);
    if (file.result == CheckedResult::kTooLarge)
      return core::InvalidArgument("replay camera: " + name + " holds more than " +
                                   std::to_string(kMaxReplayImageBytes >> 20) + " MiB");
    if (file.result != CheckedResult::kOk)
      return core::InvalidArgument("replay camera: cannot read " + name + " in " + shown_ +
                                   " (a regular file)");
    // Only PNG reaches OpenCV, which would otherwise try every codec it has.
    constexpr unsigned char kPng[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
    if (file.bytes.size() < sizeof kPng || std::memcmp(file.bytes.data(), kPng, sizeof kPng) != 0)
      return core::InvalidArgument("replay camera: " + name + " in " + shown_ +
                                   " is not a PNG image");
    cv::Mat mat;
    try {
      const cv::Mat raw(1, static_cast<int>(file.bytes.size()), CV_8UC1, file.bytes.data());
      mat = cv::imdecode(raw, cv::IMREAD_UNCHANGED);
    } catch (const cv::Exception& e) {
      return core::InvalidArgument("replay camera: cannot read " + name + " in " + shown_ + ": " +
                                   e.what());
    }
    if (mat.empty())
      return core::InvalidArgument("replay camera: cannot read " + name + " as an image");
    return internal::ToLuminance(mat, options_.bit_depth, "replay camera: " + name);
  }

  UniqueFd dir_;
  std::string folder_;
  std::string shown_;  // folder_ as messages show it
  std::vector<std::string> files_;
  ReplayOptions options_;
  CameraFormat format_;
  std::size_t next_ = 0;
  std::uint64_t sequence_ = 0;
};

}  // namespace

namespace {

UniqueFd OpenReplayFolder(const std::string& folder) {
  return UniqueFd(::open(folder.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC));
}

// The *.png regular files (no symlinks) of the folder open at `dir`, sorted.
core::StatusOr<std::vector<std::string>> ListPngsAt(const UniqueFd& dir,
                                                    const std::string& folder) {
  // A new open of the same folder (not a dup, which would share its offset),
  // for fdopendir to own.
  UniqueFd listing(::openat(dir.get(), ".", O_RDONLY | O_DIRECTORY | O_CLOEXEC));
  DIR* stream = listing ? ::fdopendir(listing.get()) : nullptr;
  if (stream == nullptr) return core::NotFound("replay camera: no folder " + ShownFolder(folder));
  listing.Release();
  std::vector<std::string> files;
  while (const dirent* entry = ::readdir(stream)) {
    const std::string name = entry->d_name;
    bool regular = entry->d_type == DT_REG;
    if (entry->d_type == DT_UNKNOWN) {
      struct stat info {};
      regular = ::fstatat(dir.get(), entry->d_name, &info, AT_SYMLINK_NOFOLLOW) == 0 &&
                S_ISREG(info.st_mode);
    }
    if (!regular || name.size() < 4) continue;
    std::string extension = name.substr(name.size() - 4);
    std::transform(extension.begin(), extension.end(), extension.begin(), [](unsigned char c) { return std::tolower(c); });
    if (extension == ".png") files.push_back(name);
  }
  ::closedir(stream);
  std::sort(files.begin(), files.end());
  return files;
}

}  // namespace

core::StatusOr<std::vector<std::string>> ListReplayImages(const std::string& folder) {
  const UniqueFd dir = OpenReplayFolder(folder);
  if (!dir) return core::NotFound("replay camera: no folder " + ShownFolder(folder));
  return ListPngsAt(dir, folder);
}

core::StatusOr<std::unique_ptr<Camera>> OpenReplayCameraAt(UniqueFd folder_fd,
                                                           const std::string& folder,
                                                           const ReplayOptions& options) {
  if (options.bit_depth < 0 || options.bit_depth > 16)
    return core::InvalidArgument("replay camera: bits " + std::to_string(options.bit_depth) + " is outside [1, 16]");
  if (!folder_fd) return core::NotFound("replay camera: no folder " + ShownFolder(folder));
  auto files = ListPngsAt(folder_fd, folder);
  if (!files.ok()) return files.status();
  if (files->empty())
    return core::NotFound("replay camera: no camera images in " + ShownFolder(folder) +
                          " (looked for *.png)");
  return std::unique_ptr<Camera>(
      new ReplayCamera(std::move(folder_fd), folder, std::move(*files), options));
}

core::StatusOr<std::unique_ptr<Camera>> OpenReplayCamera(const std::string& folder,
                                                         const ReplayOptions& options) {
  return OpenReplayCameraAt(OpenReplayFolder(folder), folder, options);
}

}  // namespace sltune::devices::hw
