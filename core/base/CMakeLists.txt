# sltune_base (sltune::base): the vocabulary every module shares and nothing
# more: Status/StatusOr, the API's limits and their range checks, number
# formatting, how a value is shown in a message (and the name a user probably meant), JSON input with positions,
# checkpoint ids, and the denormal-flushing parallel loop. Its headers keep the
# spelling "sltune/core/..." but live in their own folder, so a target that
# links only sltune::base (the CLI) cannot include core's computation headers:
# the build, not a review, keeps "the CLI links only the API and the limits".
add_library(sltune_base
  src/status.cc
  src/range_check.cc
  src/json_position.cc
  src/json_input.cc
  src/shown.cc
  src/float_environment.cc
  src/closest_name.cc
)
add_library(sltune::base ALIAS sltune_base)
sltune_unity_build(sltune_base)
target_include_directories(sltune_base PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
# json_input.h parses with nlohmann::json; parallel.h runs cv::parallel_for_.
target_link_libraries(sltune_base
  PUBLIC nlohmann_json::nlohmann_json opencv_core
  PRIVATE sltune_warnings)
