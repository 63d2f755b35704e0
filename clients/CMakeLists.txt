# sltune_client: the sltune CLI's library (commands, output formats, plots). It
# talks to sltuned only through the generated API (sltune_proto); of ours it
# links core's base (sltune::base: the API's limits, range checks, Status, JSON
# input), for its help text and checks, and scan's file encoders (sltune::scan,
# pure functions on sltune::base: the PLY, depth PNG/.npy and preview of a scan
# have one home). Neither brings core's computation: its headers are not on
# this target's include path, so the rule is the build's. Sources are globbed
# so that new files need no edit here.

# The libraries under the CLI: reports (pictures, tables) and sweeps (plans,
# slices, merged results, the report page).
add_subdirectory(report)
add_subdirectory(sweep)

file(GLOB SLTUNE_CLIENT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cc)
add_library(sltune_client ${SLTUNE_CLIENT_SOURCES})
add_library(sltune::client ALIAS sltune_client)
sltune_unity_build(sltune_client)
target_include_directories(sltune_client
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(sltune_client
  PUBLIC sltune_proto CLI11::CLI11 sltune::sweep sltune::report
  PRIVATE sltune_warnings sltune_version sltune::base sltune::scan nlohmann_json::nlohmann_json opencv_core
    opencv_imgcodecs opencv_imgproc)

file(GLOB SLTUNE_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/sltune/*.cc)
if(SLTUNE_CLI_SOURCES)
  add_executable(sltune ${SLTUNE_CLI_SOURCES})
  target_link_libraries(sltune PRIVATE sltune::client sltune_warnings)
  install(TARGETS sltune RUNTIME DESTINATION bin)
endif()
