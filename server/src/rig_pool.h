// The rigs the daemon hands to sessions, and who waits for which.
//
// Virtual rigs ("sim:...", unless listed as exclusive) are created fresh per
// session by the manager's worker, so the pool only counts their running
// slots (at most max_running_virtual) and keeps one FIFO of sessions waiting
// for a slot. An exclusive rig (every non-virtual spec, plus
// DaemonOptions::exclusive_rigs) is one object with one holder and its own
// FIFO of waiting sessions; an evaluation can hold it too.
//
// Not thread-safe: the session manager calls it under its own mutex. Opening a
// rig can take a while, so it happens outside that mutex: the pool only
// stores the opened object (OpenedRig / SetOpenedRig), and only the holder
// ever opens or uses it.
#pragma once

#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include "sltune/core/status.h"
#include "sltune/devices/checked_files.h"
#include "sltune/devices/hw/rig_check.h"
#include "sltune/devices/rig.h"
#include "sltune/v1/tuner.pb.h"

namespace sltune::server {

// Opens a rig from its spec within the daemon's bounds (devices::CreateRig;
// tests substitute a failing device).
using RigFactory = std::function<core::StatusOr<std::unique_ptr<devices::Rig>>(const std::string& spec,
                                                                               const devices::RigOpenOptions& limits)>;

class RigPool {
 public:
  RigPool(std::vector<std::string> configured, std::vector<std::string> exclusive, int max_running_virtual);

  bool IsExclusive(const std::string& spec) const;
  static bool IsVirtualSpec(const std::string& spec) { return spec.rfind("sim:", 0) == 0; }
  // Every rig to list: configured, exclusive and the built-in virtual presets.
  std::vector<std::string> KnownSpecs() const;

  // Waiting and holding. A session is in at most one queue.
  void Enqueue(const std::string& session_id, const std::string& spec);
  void Dequeue(const std::string& session_id);
  // Moves sessions from the queues to holding (their rig, or a virtual slot)
  // as far as rigs and slots allow; returns them in FIFO order.
  std::vector<std::string> Grant();
  // The session (or evaluation) holding `spec` or a slot lets go.
  void Release(const std::string& holder_id, const std::string& spec);
  // 0-based place in its queue, -1 when not queued.
  int QueuePosition(const std::string& session_id) const;
  std::vector<std::string> Queued(const std::string& spec) const;
  std::string Holder(const std::string& spec) const;  // exclusive rigs; "" when free
  // An evaluation takes a free exclusive rig without queueing; false when held or queued for.
  bool TryHold(const std::string& holder_id, const std::string& spec);

  // The exclusive rig's object, opened by its first holder (nullptr before).
  devices::Rig* OpenedRig(const std::string& spec) const;
  void SetOpenedRig(const std::string& spec, std::unique_ptr<devices::Rig> rig);

 private:
  struct Exclusive {
    std::unique_ptr<devices::Rig> rig;
    std::string holder;
    std::deque<std::string> queue;
  };

  std::vector<std::string> configured_;
  std::set<std::string> exclusive_specs_;
  int max_running_virtual_;
  std::map<std::string, Exclusive> exclusive_;
  std::deque<std::pair<std::string, std::string>> virtual_queue_;  // (session, spec)
  std::set<std::string> virtual_running_;
};

// RigInfo without state/holder/queue (the manager fills those in): a rig
// from the opened object when there is one (no I/O); else a virtual rig from
// its scene (no rendering, but sim:PATH reads the scene file: call it without
// the manager's lock; with `checked`, its scene is parsed from the bytes the
// rule read), another rig by its spec alone.
core::StatusOr<v1::RigInfo> DescribeSpec(const std::string& spec, const devices::Rig* opened,
                                         const devices::CheckedRigSource* checked = nullptr);
// DescribeSpec(spec, nullptr), which tests may replace (a slow scene file).
using SpecDescriber = std::function<core::StatusOr<v1::RigInfo>(const std::string& spec)>;

// A CheckRigRequest's options (unset fields: the engine's defaults) for a
// check run under `owner`. Ranges are the engine's (hw::CheckRig refuses them).
devices::hw::RigCheckOptions ToCheckOptions(const v1::CheckRigRequest& request, const std::string& owner);
// The report for the wire; `rig` is the rig's RigInfo (spec, kind, state).
v1::RigCheckReport ToProto(const devices::hw::RigCheckReport& report, v1::RigInfo rig);

// A session's share of its rig's capture counters (Rig::capture_stats): made
// when a run of the session has acquired the rig, it adds what the rig counts
// from then on to the totals of the session's earlier runs (Session fields
// capture_rate_hz, dropped_frames, retried_frames, capture_seconds), and gives each
// iteration the counters since the previous one (PhaseTimes). Not
// thread-safe: the manager calls it under its mutex; the rig must outlive it.
class CaptureAccounting {
 public:
  CaptureAccounting(const devices::Rig& rig, const v1::Session& prior);
  // Sets the session's totals to the earlier runs' plus this run's so far;
  // with `iteration`, also that iteration's counters (since the last call).
  void Update(v1::Session* info, v1::PhaseTimes* iteration);

 private:
  const devices::Rig& rig_;
  devices::CaptureStats prior_;  // the earlier runs' totals
  devices::CaptureStats start_;  // the rig's counters when this run took it
  devices::CaptureStats last_;   // ... at the previous Update
};

}  // namespace sltune::server
