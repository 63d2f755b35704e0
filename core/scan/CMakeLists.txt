# sltune_scan: projector-camera calibration (Moreno-Taubin) and triangulation
# of a decoded column map into metric 3D, and the byte encodings of what a scan
# gives (PLY, depth PNG and .npy, Open3D intrinsics, a preview). Pure
# computation like core: no file I/O (encoders return bytes), no threads of its
# own. Every calibration algorithm is OpenCV calib3d's but the camera corners' model fit
# (src/corner_model.h). docs/calibration.md.
# It needs only the base of core (status, range checks, ParallelFor), not its
# computation: the CLI, which uses its file encoders, links no more than that.

add_library(sltune_scan
  src/board.cc
  src/camera_corners.cc
  src/corner_model.cc
  src/projector_corners.cc
  src/calibration.cc
  src/pose_contribution.cc
  src/pose_plausibility.cc
  src/calibration_json.cc
  src/triangulation.cc
  src/scan_outputs.cc
  src/normals.cc
  src/cloud_preview.cc
  src/depth_score.cc
)
add_library(sltune::scan ALIAS sltune_scan)
sltune_unity_build(sltune_scan)
target_include_directories(sltune_scan
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(sltune_scan
  PUBLIC sltune::base opencv_core
  PRIVATE sltune_warnings opencv_calib3d opencv_imgproc opencv_imgcodecs nlohmann_json::nlohmann_json)
