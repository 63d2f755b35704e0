// Are poses that come from outside (a client's prior poses: Calibrate's
// prior_poses) views of one board by one rig? Calibrate trusts its poses:
// three identical made-up poses fit each other perfectly (0.008 px RMS) and
// gave a 124.8 m baseline for a 0.12 m rig (issue 27). These checks need no
// intrinsics, so they run before any fit:
//
// 1. each corner inside its device's image ([-0.5, W - 0.5] x [-0.5, H - 0.5]);
// 2. each device's corners a view of the board: the board plane maps to an
//    image by a homography, so the least-squares homography of the board's
//    corners fits them to lens distortion (kMaxBoardFitResidual of the
//    corners' spread), where made-up corners miss by a third of it;
// 3. no pose repeating an earlier one (camera corners within kDuplicatePosePx
//    RMS): the same view twice adds nothing and makes the fit degenerate;
// 4. one rig: every pose's corner pairs satisfy one epipolar geometry (a
//    fundamental matrix fitted robustly over all poses) to
//    kMaxEpipolarResidual of the larger image's diagonal; a pose whose
//    projector corners belong to another relative pose misses it (limits.h
//    has the figures).
//    Needs two poses; corners on one plane fit many such matrices, so
//    coplanar poses pass this step (step 3 refuses exact repeats).
#pragma once

#include <opencv2/core/types.hpp>
#include <string_view>
#include <vector>

#include "sltune/core/status.h"
#include "sltune/scan/board.h"
#include "sltune/scan/calibration.h"

namespace sltune::scan {

// INVALID_ARGUMENT naming the first implausible pose as NAME[i] (`name` is
// the caller's field, "prior_poses"), the figure and its bound. Poses must
// hold board.corner_count() corners per device; NaN corners are left out
// as in Calibrate, and a pose with fewer than half the board is refused.
core::Status CheckPosesPlausible(const std::vector<PoseObservation>& poses, const BoardSpec& board,
                                 cv::Size camera_size, cv::Size projector_size,
                                 std::string_view name);

}  // namespace sltune::scan
