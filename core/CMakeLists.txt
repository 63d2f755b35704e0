# sltune_base (sltune::base): status, limits, range checks, number formatting
# (core/base); core, scan and the CLI build on it.
add_subdirectory(base)

# sltune_core: pure computation. No I/O, no gRPC, no threads of its own.
add_library(sltune_core
  src/pattern_set.cc
  src/penalty.cc
  src/zncc_features.cc
  src/decoder.cc
  src/loss.cc
  src/decode.cc
  src/own_code.cc
  src/column_decoder.cc
  src/column_consistency.cc
  src/lit_mask.cc
  src/optimizer.cc
  src/metrics.cc
  src/gemm.cc
  src/codes.cc
  src/ground_truth.cc
  src/alacarte.cc
  src/evaluation.cc
  src/jacobian.cc
  src/tuning.cc
  src/presets.cc
  src/cost.cc
  src/eta.cc
  src/convergence.cc
  src/frame_stats.cc
)
add_library(sltune::core ALIAS sltune_core)
sltune_unity_build(sltune_core)
target_include_directories(sltune_core
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(sltune_core
  PUBLIC sltune::base opencv_core
  PRIVATE sltune_warnings Eigen3::Eigen nlohmann_json::nlohmann_json)

# sltune_scan (sltune::scan): calibration and triangulation, on top of core.
add_subdirectory(scan)
