# sltune_report (sltune::report): what every picture and generated page of the
# project draws and prints with: axes, the palette, canvases and PNG bytes,
# colour scales, markdown tables, numbers as text, facts about the machine, and writing the
# files. OpenCV and core's base (Status) only: no gRPC, protobuf or CLI11, so
# the doc generators, which link core and devices, use it as the CLI does.

add_library(sltune_report
  src/canvas.cc
  src/axes.cc
  src/colour_scale.cc
  src/line_plot.cc
  src/markdown.cc
  src/numbers.cc
  src/machine.cc
  src/files.cc
  src/spectrum.cc
  src/value_map.cc
)
add_library(sltune::report ALIAS sltune_report)
sltune_unity_build(sltune_report)
target_include_directories(sltune_report PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(sltune_report
  PUBLIC opencv_core sltune::base
  PRIVATE sltune_warnings opencv_imgcodecs opencv_imgproc)

