# What the tests share instead of copying it: temporary folders, whole-file
# reads and writes, the small board scene (sltune_test_support), and sltuned and
# sltune as child processes with the end-to-end base fixture
# (sltune_test_processes, which needs the client library's Subprocess).
add_library(sltune_test_support STATIC src/temp_dir.cc src/files.cc src/small_board.cc)
target_include_directories(sltune_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(sltune_test_support PUBLIC nlohmann_json::nlohmann_json PRIVATE sltune_warnings)
# The small board is the preset of the source tree, read when a test asks for it.
target_compile_definitions(sltune_test_support PRIVATE
  SLTUNE_BOARD_PRESET="${PROJECT_SOURCE_DIR}/devices/sim/presets/board.json")

add_library(sltune_test_processes STATIC src/daemon_process.cc src/cli_process.cc src/end_to_end_test.cc)
target_link_libraries(sltune_test_processes PUBLIC sltune_test_support sltune::client GTest::gtest
  PRIVATE sltune_warnings)
target_compile_definitions(sltune_test_processes PRIVATE SLTUNE_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")

add_executable(sltune_support_tests support_test.cc)
target_link_libraries(sltune_support_tests PRIVATE sltune_test_processes sltune_warnings GTest::gtest_main)
gtest_discover_tests(sltune_support_tests DISCOVERY_TIMEOUT 60)
