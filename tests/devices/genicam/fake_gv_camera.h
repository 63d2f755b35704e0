// Aravis's GigE Vision camera simulator for the GenICam tests, on loopback:
// as a process (arv-fake-gv-camera-0.8 from Debian's aravis-tools, the
// camera a user would try first) or inside the test process (ArvGvFakeCamera
// with a fill callback: frames the test draws). Either binds UDP
// 127.0.0.1:3956, the GigE Vision control port, so these tests run one at a
// time (RESOURCE_LOCK in tests/CMakeLists.txt); serials are unique per
// process and camera, so a camera left over by another run is never taken
// for this one.
#pragma once

#include <arv.h>
#include <sys/types.h>

#include <functional>
#include <memory>
#include <string>

#include "sltune/core/status.h"

namespace sltune::devices::hw::testing {

// "sl<pid>n<k>": under the 16 bytes a GigE Vision serial holds.
std::string UniqueSerial();

// Polls discovery until it lists `id`, at most `seconds` (each pass takes
// about a second); `alive` (may be null) is asked between passes.
core::Status WaitUntilDiscovered(const std::string& id, double seconds, const std::function<bool()>& alive = nullptr);

class FakeCameraProcess {
 public:
  // Starts arv-fake-gv-camera-0.8 -i 127.0.0.1 -s SERIAL [-r LOST] and
  // waits until discovery finds it. `lost_per_thousand`: GVSP packets the
  // simulator drops, per thousand.
  static core::StatusOr<std::unique_ptr<FakeCameraProcess>> Start(double lost_per_thousand = 0);
  ~FakeCameraProcess();
  FakeCameraProcess(const FakeCameraProcess&) = delete;
  FakeCameraProcess& operator=(const FakeCameraProcess&) = delete;

  const std::string& id() const { return id_; }  // "Aravis-Fake-SERIAL"
  // SIGKILL and reap: the camera vanishes mid-whatever (no goodbye on the wire).
  void Kill();
  // After Kill(): the same camera (serial, lost ratio) comes back, and
  // discovery finds it again.
  core::Status Restart();

 private:
  FakeCameraProcess(std::string serial, double lost_per_thousand) :
      serial_(std::move(serial)), lost_per_thousand_(lost_per_thousand), id_("Aravis-Fake-" + serial_) {}
  core::Status Spawn();
  bool Alive();

  std::string serial_;
  double lost_per_thousand_ = 0;
  pid_t pid_ = -1;
  std::string id_;
};

// An ArvGvFakeCamera in this process whose frames `fill` draws: it gets the
// buffer (its width, height and pixel format set) and writes the pixels.
class InProcessFakeCamera {
 public:
  using Fill = std::function<void(ArvBuffer* buffer, unsigned char* data, ArvPixelFormat format)>;
  // `trigger_hz`: how often the simulator looks for a software trigger (its
  // default, 25 Hz, would make every triggered frame wait up to 40 ms).
  static core::StatusOr<std::unique_ptr<InProcessFakeCamera>> Start(Fill fill, double trigger_hz = 500);
  ~InProcessFakeCamera();
  InProcessFakeCamera(const InProcessFakeCamera&) = delete;
  InProcessFakeCamera& operator=(const InProcessFakeCamera&) = delete;

  const std::string& id() const { return id_; }
  // The share of GVSP packets the simulator drops from now on, [0, 1].
  void SetLostRatio(double ratio);
  // The camera is gone (its control and stream ports close: no goodbye on
  // the wire), then the same camera (serial, fill, lost ratio) is back.
  void Vanish();
  core::Status Return();

 private:
  InProcessFakeCamera() = default;
  core::Status Open();
  void Close();
  static void OnFill(ArvBuffer* buffer, void* self, guint32 exposure_us, guint32 gain, ArvPixelFormat format);

  ArvGvFakeCamera* camera_ = nullptr;
  Fill fill_;
  std::string serial_;
  std::string id_;
  double trigger_hz_ = 500;
  double lost_ratio_ = 0;
};

}  // namespace sltune::devices::hw::testing
