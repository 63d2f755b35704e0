# sltune_sweep (sltune::sweep): sweep plans, slices, merging the slices'
# results and the trade-off report, as functions of JSON with Status errors.
# No gRPC, protobuf or CLI11: the CLI (clients/src/sweep_*.cc) parses the
# options, runs the sessions and maps a Status to its exit codes; the plan's
# TuningSpec fields are checked through a callback (plan.h's SpecCheck), so a
# client of another API (the Python client) checks them against its own.
add_library(sltune_sweep
  src/plan_schema.cc
  src/plan.cc
  src/default_plan.cc
  src/files.cc
  src/merge.cc
  src/run_facts.cc
  src/report_rows.cc
  src/report_plots.cc
  src/report_text.cc
  src/report.cc
)
add_library(sltune::sweep ALIAS sltune_sweep)
sltune_unity_build(sltune_sweep)
target_include_directories(sltune_sweep
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(sltune_sweep
  PUBLIC nlohmann_json::nlohmann_json sltune::base
  PRIVATE sltune_warnings sltune::report opencv_core opencv_imgproc)
