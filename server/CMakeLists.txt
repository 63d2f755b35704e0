# sltune_server: the daemon's library (session manager, state directory, rig
# pool, the Tuner gRPC service, configuration) and the sltuned executable.
# grpc::Status is used only in this module. Sources are globbed so that new
# files need no edit here.

file(GLOB SLTUNE_SERVER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cc)
add_library(sltune_server ${SLTUNE_SERVER_SOURCES})
add_library(sltune::server ALIAS sltune_server)
sltune_unity_build(sltune_server)
target_include_directories(sltune_server
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(sltune_server
  PUBLIC sltune::core sltune::devices sltune_proto
  PRIVATE sltune_warnings sltune_version spdlog::spdlog nlohmann_json::nlohmann_json OpenSSL::Crypto
    gRPC::grpc++_reflection)

file(GLOB SLTUNED_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/sltuned/*.cc)
if(SLTUNED_SOURCES)
  add_executable(sltuned ${SLTUNED_SOURCES})
  # main.cc uses the daemon's internal headers (config.h, tuner_server.h).
  target_include_directories(sltuned PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
  target_link_libraries(sltuned PRIVATE sltune::server sltune_warnings spdlog::spdlog CLI11::CLI11
    nlohmann_json::nlohmann_json gRPC::grpc++_reflection)
  install(TARGETS sltuned RUNTIME DESTINATION bin)
endif()
