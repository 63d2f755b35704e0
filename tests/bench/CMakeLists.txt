# Bench programs: they print JSON with ratios against yardsticks measured in
# the same run (machines here are shared and noisy). Not part of ctest.
add_executable(sltune_core_bench core_bench.cc)
target_include_directories(sltune_core_bench SYSTEM PRIVATE ${OpenBLAS_INCLUDE_DIRS})
# The GemmProbe (core/src/gemm.h) measures how sharp each state's softmax is.
target_include_directories(sltune_core_bench PRIVATE ${PROJECT_SOURCE_DIR}/core/src)
target_link_libraries(sltune_core_bench PRIVATE sltune::core sltune::report sltune_warnings ${OpenBLAS_LIBRARIES}
                      Eigen3::Eigen nlohmann_json::nlohmann_json)

# The virtual rig's speed (issue 3, section 5): images/s and the cost of each
# optional effect as ratios to the plain board, measured in the same run.
add_executable(sltune_sim_bench sim_bench.cc)
target_link_libraries(sltune_sim_bench PRIVATE sltune::devices sltune::core sltune_warnings nlohmann_json::nlohmann_json)

# Issue 5: 50 concurrent WatchSession clients must leave the iteration rate
# within 10% of the unwatched rate (in-process daemon over a unix socket).
add_executable(sltune_watchers_bench watchers_bench.cc)
target_include_directories(sltune_watchers_bench PRIVATE ${PROJECT_SOURCE_DIR}/server/src)
target_link_libraries(sltune_watchers_bench PRIVATE sltune::server sltune_warnings spdlog::spdlog
                      nlohmann_json::nlohmann_json)

# Issue 13: whole sessions through the daemon's engine, their phase times, and
# whether a session is as fast at its end (a trained, sharp softmax) as at its start.
add_executable(sltune_session_bench session_bench.cc)
target_include_directories(sltune_session_bench PRIVATE ${PROJECT_SOURCE_DIR}/server/src)
target_link_libraries(sltune_session_bench PRIVATE sltune::server sltune::client sltune::report sltune_warnings spdlog::spdlog
                      nlohmann_json::nlohmann_json)

# Issue 29: a session through the GigE Vision stack (an in-process Aravis fake
# camera streaming the virtual rig's images) against the virtual rig directly:
# capture rate ratio, held-out exact, lost-packet runs; --table writes docs/genicam.md.
if(SLTUNE_WITH_GENICAM)
  add_executable(sltune_genicam_bench genicam_bench.cc ${PROJECT_SOURCE_DIR}/tests/devices/genicam/fake_gv_camera.cc
                 ${PROJECT_SOURCE_DIR}/tests/devices/genicam/virtual_genicam_rig.cc)
  target_link_libraries(sltune_genicam_bench PRIVATE sltune::devices sltune::core sltune_warnings
                        nlohmann_json::nlohmann_json PkgConfig::SLTUNE_GENICAM)
endif()
