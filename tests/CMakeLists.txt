# Unit tests live under tests/MODULE/, one binary per module (core, devices,
# server, clients); tests/support is what they share (temporary folders, the
# small board, the daemon and CLI as processes); tests/bench holds the benchmark
# programs (the doc generators are in tools/).
add_subdirectory(support)

file(GLOB SLTUNE_CORE_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/core/*.cc)
add_executable(sltune_core_tests ${SLTUNE_CORE_TEST_SOURCES})
target_link_libraries(sltune_core_tests PRIVATE sltune::core sltune_warnings GTest::gtest_main nlohmann_json::nlohmann_json)
# White-box kernel tests read core's internal headers.
target_include_directories(sltune_core_tests PRIVATE ${PROJECT_SOURCE_DIR}/core/src)
sltune_unity_build(sltune_core_tests)
gtest_discover_tests(sltune_core_tests DISCOVERY_TIMEOUT 60)

file(GLOB SLTUNE_DEVICES_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/devices/*.cc)
if(NOT SLTUNE_WITH_X11)
  # The projector window and screen camera under Xvfb: a build without the X11
  # backend has only its stub, which backends_test.cc checks.
  list(FILTER SLTUNE_DEVICES_TEST_SOURCES EXCLUDE REGEX "/hw_x11_test\\.cc$")
endif()
if(SLTUNE_DEVICES_TEST_SOURCES)
  add_executable(sltune_devices_tests ${SLTUNE_DEVICES_TEST_SOURCES})
  # calib3d: the calibration presets' corners are checked with findChessboardCornersSB.
  target_link_libraries(sltune_devices_tests PRIVATE sltune::devices sltune::core sltune_test_support sltune_warnings
    GTest::gtest_main opencv_calib3d)
  sltune_unity_build(sltune_devices_tests)
  gtest_discover_tests(sltune_devices_tests DISCOVERY_TIMEOUT 60)
endif()

# GenICam cameras against Aravis's GigE Vision simulator (tests/devices/genicam/):
# every simulated camera binds UDP 127.0.0.1:3956, GigE Vision's control port,
# so within a ctest run these tests take a lock (one at a time) and live apart
# from the other device tests, which need not wait for them.
if(SLTUNE_WITH_GENICAM)
  file(GLOB SLTUNE_GENICAM_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/devices/genicam/*.cc)
  add_executable(sltune_genicam_tests ${SLTUNE_GENICAM_TEST_SOURCES})
  target_link_libraries(sltune_genicam_tests PRIVATE sltune::devices sltune::core sltune_test_support sltune_warnings GTest::gtest_main
    PkgConfig::SLTUNE_GENICAM)
  gtest_discover_tests(sltune_genicam_tests DISCOVERY_TIMEOUT 60
    PROPERTIES RESOURCE_LOCK sltune_gvcp_loopback TIMEOUT 120)
  # The GigE Vision rig served as a remote agent, for `sltune calibrate` and
  # `sltune scan` through a daemon (tests/python/test_genicam_cli.py).
  add_executable(sltune_genicam_test_agent devices/genicam_agent/main.cc devices/genicam/virtual_genicam_rig.cc
    devices/genicam/fake_gv_camera.cc)
  target_link_libraries(sltune_genicam_test_agent PRIVATE sltune::devices sltune::core sltune_warnings
    PkgConfig::SLTUNE_GENICAM spdlog::spdlog)
  target_include_directories(sltune_genicam_test_agent PRIVATE ${PROJECT_SOURCE_DIR}/devices/src
    ${CMAKE_CURRENT_SOURCE_DIR}/devices/genicam)
endif()

file(GLOB SLTUNE_SERVER_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/server/*.cc)
if(SLTUNE_SERVER_TEST_SOURCES)
  add_executable(sltune_server_tests ${SLTUNE_SERVER_TEST_SOURCES})
  # spdlog: tests that read what the daemon logs (failing_disk_test).
  target_link_libraries(sltune_server_tests PRIVATE sltune::server sltune_test_support sltune_warnings GTest::gtest_main GTest::gmock
    nlohmann_json::nlohmann_json spdlog::spdlog)
  # core/src: the GemmProbe of the session denormals test.
  target_include_directories(sltune_server_tests PRIVATE ${PROJECT_SOURCE_DIR}/server/src ${PROJECT_SOURCE_DIR}/core/src)
  sltune_unity_build(sltune_server_tests)
  gtest_discover_tests(sltune_server_tests DISCOVERY_TIMEOUT 60)
endif()

# Client tests, and the end-to-end tests that run sltuned and sltune as processes.
file(GLOB SLTUNE_CLIENT_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/clients/*.cc)
if(SLTUNE_CLIENT_TEST_SOURCES)
  add_executable(sltune_client_tests ${SLTUNE_CLIENT_TEST_SOURCES})
  # sltune::core for the defaults and limits that spec_limits_test compares the help and the proto with.
  target_link_libraries(sltune_client_tests PRIVATE sltune::client sltune::core sltune_test_processes sltune_warnings
    GTest::gtest_main nlohmann_json::nlohmann_json)
  target_include_directories(sltune_client_tests PRIVATE ${PROJECT_SOURCE_DIR}/clients/src)
  target_compile_definitions(sltune_client_tests PRIVATE SLTUNE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  sltune_unity_build(sltune_client_tests)
  gtest_discover_tests(sltune_client_tests DISCOVERY_TIMEOUT 60)
endif()

# sltune::scan: calibration, triangulation and the scan outputs, on a synthetic rig.
file(GLOB SLTUNE_SCAN_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/scan/*.cc)
if(SLTUNE_SCAN_TEST_SOURCES)
  add_executable(sltune_scan_tests ${SLTUNE_SCAN_TEST_SOURCES})
  target_link_libraries(sltune_scan_tests PRIVATE sltune::scan sltune::core sltune_warnings GTest::gtest_main
    opencv_calib3d opencv_imgproc opencv_imgcodecs nlohmann_json::nlohmann_json)
  sltune_unity_build(sltune_scan_tests)
  gtest_discover_tests(sltune_scan_tests DISCOVERY_TIMEOUT 60)
endif()

# The fuzz harnesses replayed over their corpora (tests/fuzz/CMakeLists.txt);
# a fuzzing tree adds tests/fuzz itself, with libFuzzer.
if(NOT SLTUNE_FUZZ)
  add_subdirectory(fuzz)
endif()

if(SLTUNE_BUILD_BENCH)
  add_subdirectory(bench)
endif()

# The hardware libraries the programs need follow SLTUNE_WITH_* (and the CLI
# needs none): check_hardware_libraries.cmake reads their NEEDED entries.
find_program(SLTUNE_READELF NAMES readelf REQUIRED DOC "binutils' readelf: the link check of the backends")
set(SLTUNE_LINK_CHECKED_PROGRAMS $<TARGET_FILE:sltune-agent> $<TARGET_FILE:sltune_devices_tests>)
set(SLTUNE_DEPFILES_CHECK "")
if(CMAKE_GENERATOR MATCHES "Makefiles")  # Ninja keeps its dependencies in .ninja_deps
  set(SLTUNE_DEPFILES_CHECK -DDEPFILES_UNDER=${CMAKE_BINARY_DIR})
endif()
add_test(NAME Build.HardwareLibrariesFollowTheBackendOptions
  COMMAND ${CMAKE_COMMAND} -DREADELF=${SLTUNE_READELF} -DWITH_LIBCAMERA=${SLTUNE_WITH_LIBCAMERA}
    -DWITH_X11=${SLTUNE_WITH_X11} -DWITH_GENICAM=${SLTUNE_WITH_GENICAM} -DDAEMON=$<TARGET_FILE:sltuned> -DCLI=$<TARGET_FILE:sltune>
    "-DOTHERS=${SLTUNE_LINK_CHECKED_PROGRAMS}" ${SLTUNE_DEPFILES_CHECK}
    -P ${CMAKE_CURRENT_SOURCE_DIR}/check_hardware_libraries.cmake)
