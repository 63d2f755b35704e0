# libFuzzer harnesses, one per parser that takes outside bytes (docs/reliability.md).
# - SLTUNE_FUZZ=ON (the clang tree of `deploy/setup.sh --fuzz`, ASan/UBSan on):
#   fuzz_NAME, libFuzzer programs that `deploy/fuzz.sh` runs on the seed
#   corpora in corpus/NAME.
# - Otherwise (every test tree): fuzz_replay_NAME, the same harness with a
#   plain main (replay_main.cc), and a ctest that runs it once over corpus/NAME
#   and regressions/NAME (inputs that once failed).
set(SLTUNE_FUZZERS
  scene           # sim: scene JSON
  tuning_spec     # --spec FILE (protobuf JSON) through the daemon's ResolveSpec
  penalty         # penalty specs and table JSON
  daemon_config   # sltuned.json
  checkpoint      # tuning checkpoints (c-IIIIIIII.ckpt)
  session_files   # session.json, status.json, progress.jsonl of a state directory
  frame_codec     # the RigAgent protocol's camera frames
  camera_image    # the PNG images of `sltune decode`
  pattern_files   # pattern sets as JSON, CSV, .npy and PNG bands
  remote_spec     # remote:HOST:PORT?OPTIONS rig specs
  calibration_json  # calibration files, which the daemon's Scan and Decode take from clients
)
function(sltune_fuzz_harness target source)
  add_executable(${target} ${source} ${ARGN})
  target_link_libraries(${target} PRIVATE sltune::server sltune::client sltune_warnings)
  target_include_directories(${target} PRIVATE
    ${PROJECT_SOURCE_DIR}/server/src ${PROJECT_SOURCE_DIR}/devices/src ${PROJECT_SOURCE_DIR}/core/src
    ${PROJECT_SOURCE_DIR}/tests)
endfunction()

if(SLTUNE_FUZZ)
  add_custom_target(sltune_fuzzers)
  foreach(name IN LISTS SLTUNE_FUZZERS)
    sltune_fuzz_harness(fuzz_${name} ${name}_fuzzer.cc)
    target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
    add_dependencies(sltune_fuzzers fuzz_${name})
  endforeach()
  # Not a fuzzer: writes the checkpoint harness's seeds (corpus/checkpoint).
  add_executable(make_checkpoint_seeds make_checkpoint_seeds.cc)
  target_link_libraries(make_checkpoint_seeds PRIVATE sltune::core sltune_warnings)
  target_include_directories(make_checkpoint_seeds PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  add_dependencies(sltune_fuzzers make_checkpoint_seeds)
else()
  foreach(name IN LISTS SLTUNE_FUZZERS)
    sltune_fuzz_harness(fuzz_replay_${name} ${name}_fuzzer.cc replay_main.cc)
    set(inputs ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
    if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${name})
      list(APPEND inputs ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${name})
    endif()
    add_test(NAME FuzzReplay.${name} COMMAND fuzz_replay_${name} ${inputs})
  endforeach()
endif()
