#include "fake_gv_camera.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <chrono>
#include <thread>
#include <vector>

#include "sltune/devices/hw/camera.h"

extern char** environ;

namespace sltune::devices::hw::testing {

std::string UniqueSerial() {
  static std::atomic<int> next{0};
  return "sl" + std::to_string(getpid() % 1000000) + "n" + std::to_string(next++);
}

core::Status WaitUntilDiscovered(const std::string& id, double seconds, const std::function<bool()>& alive) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  std::string last;
  while (std::chrono::steady_clock::now() < deadline) {
    if (alive && !alive()) return core::FailedPrecondition("the simulator for " + id + " exited");
    auto found = ListGenicamCameras();
    if (!found.ok()) return found.status();
    last.clear();
    for (const GenicamDeviceInfo& info : *found) {
      if (info.id == id) return core::Status::Ok();
      last += " " + info.id;
    }
  }
  return core::FailedPrecondition("discovery did not find " + id + " within " + std::to_string(seconds) +
                                  " s (found:" + (last.empty() ? std::string(" none") : last) +
                                  "); is another fake GigE Vision camera bound to 127.0.0.1:3956?");
}

namespace {

// A simulator whose control port is taken answers discovery (on the shared
// broadcast socket) but never gets its commands: the other one does. Refuse
// to start then, naming the port.
core::Status ControlPortFree() {
  const int fd = socket(AF_INET, SOCK_DGRAM, 0);
  if (fd < 0) return core::Internal(std::string("socket: ") + strerror(errno));
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_port = htons(3956);
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  const bool free = bind(fd, reinterpret_cast<const sockaddr*>(&address), sizeof address) == 0;
  close(fd);
  if (!free)
    return core::FailedPrecondition("UDP 127.0.0.1:3956 is taken (another GigE Vision camera or simulator runs: "
                                    "`ss -ulpn | grep 3956`); the GenICam tests need it to themselves");
  return core::Status::Ok();
}

}  // namespace

core::StatusOr<std::unique_ptr<FakeCameraProcess>> FakeCameraProcess::Start(double lost_per_thousand) {
  std::unique_ptr<FakeCameraProcess> process(new FakeCameraProcess(UniqueSerial(), lost_per_thousand));
  SLTUNE_RETURN_IF_ERROR(process->Spawn());
  return process;
}

core::Status FakeCameraProcess::Restart() {
  if (pid_ >= 0) return core::FailedPrecondition("the simulator is still running: Kill() it first");
  return Spawn();
}

core::Status FakeCameraProcess::Spawn() {
  SLTUNE_RETURN_IF_ERROR(ControlPortFree());
  std::vector<std::string> args = {"arv-fake-gv-camera-0.8", "-i", "127.0.0.1", "-s", serial_};
  if (lost_per_thousand_ > 0) {
    args.push_back("-r");
    args.push_back(std::to_string(lost_per_thousand_));
  }
  std::vector<char*> argv;
  for (std::string& arg : args) argv.push_back(arg.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&actions, STDERR_FILENO, "/dev/null", O_WRONLY, 0);
  pid_t pid = -1;
  const int spawned = posix_spawnp(&pid, argv[0], &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (spawned != 0)
    return core::FailedPrecondition("cannot start arv-fake-gv-camera-0.8 (install aravis-tools: deploy/setup.sh "
                                    "--tests): " + std::string(strerror(spawned)));
  pid_ = pid;
  return WaitUntilDiscovered(id_, 15, [this] { return Alive(); });
}

bool FakeCameraProcess::Alive() {
  if (pid_ < 0) return false;
  int status = 0;
  if (waitpid(pid_, &status, WNOHANG) == pid_) {
    pid_ = -1;
    return false;
  }
  return true;
}

void FakeCameraProcess::Kill() {
  if (pid_ < 0) return;
  kill(pid_, SIGKILL);
  int status = 0;
  waitpid(pid_, &status, 0);
  pid_ = -1;
}

FakeCameraProcess::~FakeCameraProcess() { Kill(); }

core::StatusOr<std::unique_ptr<InProcessFakeCamera>> InProcessFakeCamera::Start(Fill fill, double trigger_hz) {
  std::unique_ptr<InProcessFakeCamera> fake(new InProcessFakeCamera());
  fake->serial_ = UniqueSerial();
  fake->id_ = "Aravis-Fake-" + fake->serial_;
  fake->fill_ = std::move(fill);
  fake->trigger_hz_ = trigger_hz;
  SLTUNE_RETURN_IF_ERROR(fake->Open());
  return fake;
}

core::Status InProcessFakeCamera::Open() {
  SLTUNE_RETURN_IF_ERROR(ControlPortFree());
  camera_ = arv_gv_fake_camera_new("127.0.0.1", serial_.c_str());
  if (camera_ == nullptr || !arv_gv_fake_camera_is_running(camera_))
    return core::FailedPrecondition("the in-process fake GigE Vision camera did not start: is another one bound to "
                                    "127.0.0.1:3956?");
  ArvFakeCamera* camera = arv_gv_fake_camera_get_fake_camera(camera_);
  arv_fake_camera_set_trigger_frequency(camera, trigger_hz_);
  arv_fake_camera_set_fill_pattern(camera, &InProcessFakeCamera::OnFill, this);
  if (lost_ratio_ > 0) SetLostRatio(lost_ratio_);
  return WaitUntilDiscovered(id_, 15);
}

void InProcessFakeCamera::Close() {
  if (camera_ == nullptr) return;
  arv_fake_camera_set_fill_pattern(arv_gv_fake_camera_get_fake_camera(camera_), nullptr, nullptr);
  g_object_unref(camera_);  // stops its thread
  camera_ = nullptr;
}

void InProcessFakeCamera::Vanish() { Close(); }

core::Status InProcessFakeCamera::Return() {
  if (camera_ != nullptr) return core::FailedPrecondition("the fake camera is there: Vanish() it first");
  return Open();
}

void InProcessFakeCamera::OnFill(ArvBuffer* buffer, void* self, guint32 /*exposure_us*/, guint32 /*gain*/,
                                 ArvPixelFormat format) {
  // The buffer was allocated for the whole payload; Aravis offers its bytes read-only only.
  auto* data = static_cast<unsigned char*>(const_cast<void*>(arv_buffer_get_data(buffer, nullptr)));
  static_cast<InProcessFakeCamera*>(self)->fill_(buffer, data, format);
}

void InProcessFakeCamera::SetLostRatio(double ratio) {
  lost_ratio_ = ratio;
  if (camera_ != nullptr) g_object_set(camera_, "gvsp-lost-ratio", ratio, nullptr);
}

InProcessFakeCamera::~InProcessFakeCamera() { Close(); }

}  // namespace sltune::devices::hw::testing
