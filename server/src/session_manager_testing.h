// Test seam of the session manager: the same manager with another rig
// factory, so tests can stand in a device that fails (a camera unplugged mid
// session), and another describer of unopened specs (a scene file that is
// slow to read; empty = DescribeSpec). The daemon uses SessionManager::Open,
// i.e. devices::CreateRig and DescribeSpec.
#pragma once

#include <memory>

#include "rig_pool.h"
#include "sltune/server/session_manager.h"

namespace sltune::server {

core::StatusOr<std::unique_ptr<SessionManager>> OpenSessionManagerWithRigFactory(const DaemonOptions& options,
                                                                                 RigFactory factory,
                                                                                 SpecDescriber describe = {});

}  // namespace sltune::server
