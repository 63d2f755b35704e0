# The doc generators: programs that regenerate pages of docs/ (their figures and
# JSON) through the product's own libraries. Not tests and not benchmarks (as
# COLMAP keeps benchmark/ apart from src/): minutes each, not part of ctest or CI.

# Our own Fig. 9 table (docs/results.md): tunes on the virtual board, scores on
# the objects scene.
add_executable(sltune-fig9 fig9.cc)
target_link_libraries(sltune-fig9 PRIVATE sltune::core sltune::devices sltune::report sltune_warnings opencv_imgcodecs
                      opencv_imgproc nlohmann_json::nlohmann_json)

# Issue 16, section 4: docs/scanning.md and docs/scanning/*. Calibrates through
# the virtual rig, tunes on the board, scans the objects scene with every code
# and decoder, scores depth in mm.
# Its parts are in scanning_report/ (main.cc says which step is where).
add_executable(sltune-scanning-report scanning_report/main.cc scanning_report/calibration.cc
               scanning_report/runs.cc scanning_report/code_cache.cc scanning_report/figures.cc
               scanning_report/page.cc)
target_link_libraries(sltune-scanning-report PRIVATE sltune::core sltune::devices sltune::scan sltune::report
                      sltune_warnings opencv_imgcodecs opencv_imgproc nlohmann_json::nlohmann_json)
# require.h: what every generator does with a failed step.
target_include_directories(sltune-scanning-report PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})

# schedule_checks.py (docs/tradeoffs/schedule-*.json, docs/presets.md) runs the
# build's sltuned and Python package; it needs nothing built here.

# Issue 29: the preview figure of docs/hardware.md (set-up step 5), from the
# same calls as the daemon's PreviewRig, on the virtual rig.
add_executable(sltune-setup-preview setup_preview.cc)
target_link_libraries(sltune-setup-preview PRIVATE sltune::core sltune::devices sltune::report sltune_warnings
                      opencv_imgcodecs opencv_imgproc)
target_include_directories(sltune-setup-preview PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
