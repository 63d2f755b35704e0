# sltune_report (sltune::report): what every picture and generated page of the
# project draws and prints with: axes, the palette, canvases and PNG bytes,
# markdown tables, numbers as text, facts about the machine, and writing the
# files. OpenCV and core's Status only:
# no gRPC, protobuf or CLI11, so the doc generators, which link core and
# devices, use it as the CLI does.
find_package(OpenCV 4 REQUIRED COMPONENTS core imgcodecs imgproc)

add_library(sltune_report
  src/canvas.cc
  src/axes.cc
  src/line_plot.cc
  src/markdown.cc
  src/numbers.cc
  src/machine.cc
  src/files.cc
)
add_library(sltune::report ALIAS sltune_report)
sltune_unity_build(sltune_report)
target_include_directories(sltune_report PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
# Core's headers for Status; status.cc's symbols from sltune_core, which
# provides them today.
target_link_libraries(sltune_report
  PUBLIC opencv_core
    sltune_core_limits  # TODO(i28 merge): sltune_base
  PRIVATE sltune_warnings opencv_imgcodecs opencv_imgproc
    sltune::core)  # TODO(i28 merge): sltune_base

