# sltune_client: the sltune CLI's library (commands, output formats, plots). It
# talks to sltuned only through the generated API (sltune_proto); of ours it
# uses core's header-only limits (sltune_core_limits), for its help text and
# checks, the report and sweep libraries (report/, sweep/: pictures, tables,
# sweep plans and reports), and scan's file encoders (sltune::scan, pure functions: the PLY,
# depth PNG/.npy and preview of a scan have one home). Sources are globbed so
# that new files need no edit here.
find_package(CLI11 CONFIG REQUIRED)

# The libraries under the CLI: reports (pictures, tables) and sweeps.
add_subdirectory(report)
add_subdirectory(sweep)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgcodecs imgproc)

file(GLOB SLTUNE_CLIENT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cc)
add_library(sltune_client ${SLTUNE_CLIENT_SOURCES})
add_library(sltune::client ALIAS sltune_client)
sltune_unity_build(sltune_client)
target_include_directories(sltune_client
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_compile_definitions(sltune_client PRIVATE SLTUNE_VERSION="${PROJECT_VERSION}")
target_link_libraries(sltune_client
  PUBLIC sltune_proto CLI11::CLI11 sltune::sweep sltune::report
  PRIVATE sltune_warnings sltune_core_limits sltune::scan nlohmann_json::nlohmann_json opencv_core opencv_imgcodecs
    opencv_imgproc)

file(GLOB SLTUNE_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/sltune/*.cc)
if(SLTUNE_CLI_SOURCES)
  add_executable(sltune ${SLTUNE_CLI_SOURCES})
  target_link_libraries(sltune PRIVATE sltune::client sltune_warnings)
  install(TARGETS sltune RUNTIME DESTINATION bin)
endif()
