# sltune_python: the Python client package (clients/python/sltune) assembled in
# ${CMAKE_BINARY_DIR}/python: its hand-written modules copied, and sltune/v1/*_pb2.py
# and *_pb2_grpc.py generated from proto/ by protoc and Debian's grpc_python_plugin
# at build time, so the package cannot drift from the .proto (never copy them by
# hand; tests/python checks they are what protoc makes of proto/ now).
# Run from the build tree with PYTHONPATH=build/python, or install the
# python3-sltune package (bash deploy/package.sh --install-python).
find_program(SLTUNE_GRPC_PYTHON_PLUGIN grpc_python_plugin REQUIRED
  DOC "Debian's protobuf-compiler-grpc: gRPC's Python code generator")

set(SLTUNE_PYTHON_TREE ${CMAKE_BINARY_DIR}/python)
set(SLTUNE_PYTHON_TREE ${SLTUNE_PYTHON_TREE} PARENT_SCOPE)
set(proto_dir ${PROJECT_SOURCE_DIR}/proto)
set(proto_files field_limits version tuner rig)

set(generated)
set(proto_paths)
foreach(stem IN LISTS proto_files)
  list(APPEND generated ${SLTUNE_PYTHON_TREE}/sltune/v1/${stem}_pb2.py
                        ${SLTUNE_PYTHON_TREE}/sltune/v1/${stem}_pb2_grpc.py)
  list(APPEND proto_paths ${proto_dir}/sltune/v1/${stem}.proto)
endforeach()
add_custom_command(
  OUTPUT ${generated}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${SLTUNE_PYTHON_TREE}/sltune/v1
  COMMAND protobuf::protoc --proto_path=${proto_dir}
    --python_out=${SLTUNE_PYTHON_TREE} --grpc_python_out=${SLTUNE_PYTHON_TREE}
    --plugin=protoc-gen-grpc_python=${SLTUNE_GRPC_PYTHON_PLUGIN}
    ${proto_paths}
  DEPENDS ${proto_paths} protobuf::protoc
  COMMENT "Generating the Python modules of proto/sltune/v1"
  VERBATIM)

# py.typed: the package's type hints are for checkers to use (PEP 561).
file(GLOB package_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/sltune/*.py)
list(APPEND package_sources ${CMAKE_CURRENT_SOURCE_DIR}/sltune/py.typed)
set(copied)
foreach(source IN LISTS package_sources)
  get_filename_component(name ${source} NAME)
  add_custom_command(
    OUTPUT ${SLTUNE_PYTHON_TREE}/sltune/${name}
    COMMAND ${CMAKE_COMMAND} -E copy ${source} ${SLTUNE_PYTHON_TREE}/sltune/${name}
    DEPENDS ${source}
    VERBATIM)
  list(APPEND copied ${SLTUNE_PYTHON_TREE}/sltune/${name})
endforeach()
# The version has one home, project() in the top CMakeLists.txt.
file(CONFIGURE OUTPUT ${SLTUNE_PYTHON_TREE}/sltune/_version.py
  CONTENT "__version__ = \"${PROJECT_VERSION}\"  # written by clients/python/CMakeLists.txt from project()\n")
file(CONFIGURE OUTPUT ${SLTUNE_PYTHON_TREE}/sltune/v1/__init__.py
  CONTENT "# The modules of proto/sltune/v1, generated at build time (clients/python/CMakeLists.txt).\n")
# What a wheel is built from (deploy/package.sh --wheel): build/python is the
# project directory pip reads, with the generated modules inside.
foreach(name pyproject.toml README.md)
  add_custom_command(
    OUTPUT ${SLTUNE_PYTHON_TREE}/${name}
    COMMAND ${CMAKE_COMMAND} -E copy ${CMAKE_CURRENT_SOURCE_DIR}/${name} ${SLTUNE_PYTHON_TREE}/${name}
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${name}
    VERBATIM)
  list(APPEND copied ${SLTUNE_PYTHON_TREE}/${name})
endforeach()
add_custom_target(sltune_python ALL DEPENDS ${generated} ${copied})

# The python3-sltune package (its own .deb from the same CPack run: see the top
# CMakeLists.txt): Debian's path for pure-Python modules under /usr.
install(DIRECTORY ${SLTUNE_PYTHON_TREE}/sltune DESTINATION lib/python3/dist-packages
  COMPONENT python FILES_MATCHING PATTERN "*.py" PATTERN "py.typed" PATTERN "__pycache__" EXCLUDE)
install(FILES ${CMAKE_CURRENT_SOURCE_DIR}/examples/tune_and_plot.py
  DESTINATION share/doc/python3-sltune/examples COMPONENT python)
