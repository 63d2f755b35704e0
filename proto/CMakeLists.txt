# sltune_proto: C++ and gRPC code generated from proto/sltune/v1/*.proto.
# Clients depend only on this target. Generated code is compiled without our
# warning flags (it has sign-conversion warnings we do not own).

set(SLTUNE_PROTO_FILES
  sltune/v1/field_limits.proto  # the bounds of request strings (tuner.proto uses them)
  sltune/v1/version.proto
  sltune/v1/tuner.proto
  sltune/v1/rig.proto  # RigAgent: sltune-agent's protocol (issue 6, devices/src/remote)
)

set(SLTUNE_PROTO_OUT ${CMAKE_CURRENT_BINARY_DIR}/generated)
set(SLTUNE_PROTO_SOURCES)
set(SLTUNE_PROTO_HEADERS)
foreach(proto IN LISTS SLTUNE_PROTO_FILES)
  string(REGEX REPLACE "\\.proto$" "" stem "${proto}")
  set(outputs
    ${SLTUNE_PROTO_OUT}/${stem}.pb.cc
    ${SLTUNE_PROTO_OUT}/${stem}.pb.h
    ${SLTUNE_PROTO_OUT}/${stem}.grpc.pb.cc
    ${SLTUNE_PROTO_OUT}/${stem}.grpc.pb.h)
  add_custom_command(
    OUTPUT ${outputs}
    COMMAND ${CMAKE_COMMAND} -E make_directory ${SLTUNE_PROTO_OUT}
    COMMAND protobuf::protoc
      --proto_path=${CMAKE_CURRENT_SOURCE_DIR}
      --cpp_out=${SLTUNE_PROTO_OUT}
      --grpc_out=${SLTUNE_PROTO_OUT}
      --plugin=protoc-gen-grpc=$<TARGET_FILE:gRPC::grpc_cpp_plugin>
      ${CMAKE_CURRENT_SOURCE_DIR}/${proto}
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${proto} protobuf::protoc gRPC::grpc_cpp_plugin
    COMMENT "Generating C++ and gRPC code from ${proto}"
    VERBATIM)
  list(APPEND SLTUNE_PROTO_SOURCES ${SLTUNE_PROTO_OUT}/${stem}.pb.cc ${SLTUNE_PROTO_OUT}/${stem}.grpc.pb.cc)
  list(APPEND SLTUNE_PROTO_HEADERS ${SLTUNE_PROTO_OUT}/${stem}.pb.h ${SLTUNE_PROTO_OUT}/${stem}.grpc.pb.h)
endforeach()

add_library(sltune_proto ${SLTUNE_PROTO_SOURCES} ${SLTUNE_PROTO_HEADERS})
add_library(sltune::proto ALIAS sltune_proto)
# SYSTEM: users of the generated headers do not get warnings from them.
# Include as "sltune/v1/version.pb.h".
target_include_directories(sltune_proto SYSTEM PUBLIC $<BUILD_INTERFACE:${SLTUNE_PROTO_OUT}>)
target_link_libraries(sltune_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)
# Generated files define the same file-local tables: never batched into one unity source.
set_target_properties(sltune_proto PROPERTIES UNITY_BUILD OFF)
