cmake_minimum_required(VERSION 3.25)
project(sltune VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
# Every executable (demo, tests, bench, later sltuned and sltune) lands in build/bin.
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(SLTUNE_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(SLTUNE_BUILD_TESTS "Build the unit tests" ON)
option(SLTUNE_BUILD_BENCH "Build the benchmarks in tests/bench and the doc generators in tools/" ON)
option(SLTUNE_FUZZ "Build the libFuzzer harnesses of tests/fuzz (clang only; turns on SLTUNE_SANITIZE)" OFF)
option(SLTUNE_UNITY_BUILD "Compile each library as one unity source (faster clean builds)" ON)

# A library's sources compiled as one translation unit: the gRPC, protobuf,
# CLI11 and OpenCV headers that every file of it includes are parsed, and
# their inline functions compiled, once instead of once per file. The price:
# file-local names must be unique within the library: the same signature twice
# fails to compile, but a different one joins the overload set and may change
# which function a call picks (-Wunused-function then usually tells), so shared
# helpers go in one internal header. Files whose headers leak macros (Xlib,
# libcamera) are left out with SKIP_UNITY_BUILD_INCLUSION.
function(sltune_unity_build target)
  if(SLTUNE_UNITY_BUILD)
    set_target_properties(${target} PROPERTIES UNITY_BUILD ON UNITY_BUILD_MODE BATCH UNITY_BUILD_BATCH_SIZE 0)
  endif()
endfunction()

# Warnings for our own targets only (third-party headers come in as system includes).
add_library(sltune_warnings INTERFACE)
target_compile_options(sltune_warnings INTERFACE -Wall -Wextra -Wshadow -Wnon-virtual-dtor)
# Clang checks the locking annotations (server/src/thread_annotations.h):
# guarded state touched without its lock, or a *Locked function called
# without it, fails the build (the fuzzing tree is clang: .ci/run).
if(CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  target_compile_options(sltune_warnings INTERFACE -Wthread-safety -Werror=thread-safety)
endif()

# Vector width of our own kernels. Default: AVX2 + FMA (x86-64-v3) when the
# build machine has them, the ISA OpenBLAS's sgemm uses here, so the bench's
# ratios compare like with like. Set SLTUNE_ARCH to "" for a portable build.
if(NOT DEFINED SLTUNE_ARCH)
  set(SLTUNE_ARCH "")
  if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64" AND EXISTS /proc/cpuinfo)
    file(READ /proc/cpuinfo SLTUNE_CPUINFO)
    if(SLTUNE_CPUINFO MATCHES " avx2 " AND SLTUNE_CPUINFO MATCHES " fma " AND SLTUNE_CPUINFO MATCHES " bmi2 ")
      set(SLTUNE_ARCH "x86-64-v3")
    endif()
  endif()
endif()
set(SLTUNE_ARCH "${SLTUNE_ARCH}" CACHE STRING "-march= value for our code (empty: compiler default)")
if(SLTUNE_ARCH)
  add_compile_options(-march=${SLTUNE_ARCH})
endif()

if(SLTUNE_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "SLTUNE_FUZZ needs clang (libFuzzer): configure with CXX=clang++-14, as deploy/setup.sh --fuzz does")
  endif()
  set(SLTUNE_SANITIZE ON)
  # Coverage for libFuzzer in every library; the harnesses link its main (tests/fuzz).
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

if(SLTUNE_SANITIZE)
  # -O1: the sanitizers' recommended level; at -O0 Eigen's products are ~50x
  # slower and the gradient checks would dominate CI.
  add_compile_options(-O1 -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

# Every package, found once here: imported targets are visible in this
# directory and all below it, so the subdirectories only link them.
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs calib3d videoio)
find_package(Eigen3 3.3 CONFIG REQUIRED)  # core's tile products (see core/src/gemm.h)
find_package(nlohmann_json 3 CONFIG REQUIRED)
find_package(assimp CONFIG REQUIRED)  # the virtual rig's meshes (Debian 12 libassimp-dev: assimp::assimp)
find_package(Protobuf REQUIRED)       # CMake's FindProtobuf: protobuf::libprotobuf, protobuf::protoc
find_package(gRPC CONFIG REQUIRED)    # Debian's config: gRPC::grpc++, gRPC::grpc++_reflection, gRPC::grpc_cpp_plugin
find_package(spdlog CONFIG REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(OpenSSL REQUIRED)        # SHA-256 of checkpoints (libssl-dev, a gRPC dependency)
if(SLTUNE_BUILD_TESTS)
  find_package(GTest CONFIG REQUIRED)
  if(SLTUNE_BUILD_BENCH)
    find_package(OpenBLAS CONFIG REQUIRED)  # only the bench's sgemm yardsticks (tests/bench)
  endif()
endif()

# Hardware backends, each chosen at configure time (as libcamera's meson
# options choose its pipelines): SLTUNE_WITH_<NAME> is ON by default when
# pkg-config finds the package and OFF (with a message) when it does not; ON
# without the package is an error. Off, devices/src/hw/absent/<name>.cc stands
# in and opening such a device is a FAILED_PRECONDITION naming the option. A
# simulator-only build (a sweep pod, a CI box) sets both OFF and needs neither
# package. A new backend (as the GenICam camera was) is a line here,
# one in devices/CMakeLists.txt, a folder devices/src/hw/<name>/ and its stub
# devices/src/hw/absent/<name>.cc (docs/hardware.md, "Backends in a build").
macro(sltune_hardware_backend name pkg_module doc)
  set(_sltune_backend_found OFF)
  if(NOT DEFINED SLTUNE_WITH_${name} OR SLTUNE_WITH_${name})
    find_package(PkgConfig QUIET)
    if(PKG_CONFIG_FOUND)
      pkg_check_modules(SLTUNE_${name} QUIET IMPORTED_TARGET ${pkg_module})
      set(_sltune_backend_found ${SLTUNE_${name}_FOUND})
    endif()
  endif()
  option(SLTUNE_WITH_${name} "${doc}" ${_sltune_backend_found})
  if(SLTUNE_WITH_${name} AND NOT _sltune_backend_found)
    message(FATAL_ERROR "SLTUNE_WITH_${name} is ON but pkg-config finds no ${pkg_module}: "
                        "install it or configure with -DSLTUNE_WITH_${name}=OFF")
  elseif(SLTUNE_WITH_${name})
    message(STATUS "sltune: the ${pkg_module} backend is on (SLTUNE_WITH_${name}=ON)")
  else()
    message(STATUS "sltune: the ${pkg_module} backend is off (SLTUNE_WITH_${name}=OFF): ${doc} are unavailable")
  endif()
endmacro()
sltune_hardware_backend(LIBCAMERA libcamera "libcamera cameras (libcamera:ID rigs)")
sltune_hardware_backend(X11 x11 "the X11 projector window and screen camera (libcamera: and v4l2: rigs)")
sltune_hardware_backend(GENICAM aravis-0.8 "GenICam cameras through Aravis (genicam:ID rigs)")

# The version has one home, project() above: sltune/version.h (SLTUNE_VERSION)
# for every target that prints or reports it (link sltune_version).
file(CONFIGURE OUTPUT ${CMAKE_BINARY_DIR}/generated/sltune/version.h CONTENT
"// Generated by the top CMakeLists.txt from project(). Do not edit.
#pragma once

#define SLTUNE_VERSION \"${PROJECT_VERSION}\"
")
add_library(sltune_version INTERFACE)
target_include_directories(sltune_version INTERFACE $<BUILD_INTERFACE:${CMAKE_BINARY_DIR}/generated>)

# Installed files belong to the `daemon` component (the sltune package) unless
# they name another (clients/python: `python`, the python3-sltune package).
set(CMAKE_INSTALL_DEFAULT_COMPONENT_NAME daemon)

add_subdirectory(core)
add_subdirectory(devices)
add_subdirectory(proto)
add_subdirectory(server)
add_subdirectory(clients)

# "The CLI links only the API and core's base", checked here: the targets a
# target links, directly or through others, must not include any of ARGN.
# (Its compile-time half: core's computation headers are not on the include
# path of a target that links only sltune::base.)
function(sltune_link_closure target out)
  set(seen "")
  set(pending ${target})
  while(pending)
    list(POP_FRONT pending current)
    if(NOT TARGET ${current})
      continue()
    endif()
    get_target_property(aliased ${current} ALIASED_TARGET)
    if(aliased)
      set(current ${aliased})
    endif()
    get_target_property(imported ${current} IMPORTED)
    if(current IN_LIST seen OR imported)  # third-party targets link none of ours
      continue()
    endif()
    list(APPEND seen ${current})
    get_target_property(type ${current} TYPE)
    set(links "")
    if(NOT type STREQUAL "INTERFACE_LIBRARY")
      get_target_property(links ${current} LINK_LIBRARIES)
    endif()
    get_target_property(interface_links ${current} INTERFACE_LINK_LIBRARIES)
    foreach(link IN LISTS links interface_links)
      string(REGEX REPLACE "^\\$<LINK_ONLY:(.*)>$" "\\1" link "${link}")
      if(link AND NOT link MATCHES "NOTFOUND$")
        list(APPEND pending ${link})
      endif()
    endforeach()
  endwhile()
  set(${out} ${seen} PARENT_SCOPE)
endfunction()
function(sltune_check_links_none target)
  sltune_link_closure(${target} closure)
  foreach(forbidden IN LISTS ARGN)
    if(forbidden IN_LIST closure)
      message(FATAL_ERROR "${target} links ${forbidden} (its targets: ${closure}); "
                          "the CLI may link only the API (sltune_proto) and core's base (sltune::base)")
    endif()
  endforeach()
endfunction()
foreach(cli_target IN ITEMS sltune_client sltune)
  if(TARGET ${cli_target})
    sltune_check_links_none(${cli_target} sltune_core sltune_devices sltune_server)
  endif()
endforeach()
# Not with SLTUNE_FUZZ: the harnesses' tree builds only what they link.
if(NOT SLTUNE_FUZZ)
  add_subdirectory(clients/python)
endif()

if(SLTUNE_FUZZ)
  add_subdirectory(tests/fuzz)
endif()

if(SLTUNE_BUILD_TESTS)
  enable_testing()
  include(GoogleTest)
  add_subdirectory(tests)
endif()

# The doc generators (sltune-fig9, sltune-scanning-report): programs that
# regenerate pages of docs/, built with the benchmarks.
if(SLTUNE_BUILD_BENCH)
  add_subdirectory(tools)
endif()

# Installation and the Debian package (bash deploy/package.sh). Executables go to
# bin/ under the prefix (/usr in the package); the unit and the config have fixed
# system paths.
include(GNUInstallDirs)
install(FILES deploy/systemd/sltuned.service DESTINATION /lib/systemd/system)
install(FILES deploy/sltuned.example.json DESTINATION /etc/sltune RENAME sltuned.json)
file(GLOB SLTUNE_DOC_FILES ${PROJECT_SOURCE_DIR}/docs/*.md)
install(FILES README.md ${SLTUNE_DOC_FILES} DESTINATION ${CMAKE_INSTALL_DOCDIR})

# Two packages from one CPack run (bash deploy/package.sh): `sltune` (the daemon,
# the CLI, the agent, the unit, the docs) and `python3-sltune` (the Python client,
# architecture-independent). Separate, because a notebook that talks to a remote
# daemon needs neither the daemon nor its system user and C++ libraries, and a
# rig's host needs no Python; the same version number keeps client and proto in
# step (python3-sltune depends on nothing of sltune's at run time).
set(CPACK_GENERATOR DEB)
set(CPACK_DEB_COMPONENT_INSTALL ON)
set(CPACK_COMPONENTS_ALL daemon python)
set(CPACK_PACKAGE_NAME sltune)
set(CPACK_PACKAGE_VENDOR "sltune developers")
set(CPACK_PACKAGE_CONTACT "sltune developers <dev@sltune.invalid>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "auto-tunes structured-light 3D scanners by optical SGD")
set(CPACK_PACKAGE_DIRECTORY ${CMAKE_BINARY_DIR}/packages)
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION science)
set(CPACK_DEBIAN_DAEMON_PACKAGE_NAME sltune)
set(CPACK_DEBIAN_DAEMON_PACKAGE_SHLIBDEPS ON)
set(CPACK_DEBIAN_DAEMON_PACKAGE_DEPENDS "adduser")
set(CPACK_DEBIAN_DAEMON_PACKAGE_CONTROL_EXTRA
  ${PROJECT_SOURCE_DIR}/deploy/debian-scripts/postinst
  ${PROJECT_SOURCE_DIR}/deploy/debian-scripts/prerm
  ${PROJECT_SOURCE_DIR}/deploy/debian-scripts/conffiles)
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION ON)
set(CPACK_COMPONENT_DAEMON_DESCRIPTION "auto-tunes structured-light 3D scanners by optical SGD: sltuned, sltune, sltune-agent")
set(CPACK_DEBIAN_PYTHON_PACKAGE_NAME python3-sltune)
set(CPACK_DEBIAN_PYTHON_PACKAGE_ARCHITECTURE all)
set(CPACK_DEBIAN_PYTHON_PACKAGE_SECTION python)
set(CPACK_DEBIAN_PYTHON_PACKAGE_SHLIBDEPS OFF)
# Debian 12's: gRPC 1.51 and protobuf 3.21, as the daemon is built with.
set(CPACK_DEBIAN_PYTHON_PACKAGE_DEPENDS "python3 (>= 3.9), python3-grpcio (>= 1.51), python3-protobuf (>= 3.21), python3-numpy")
set(CPACK_DEBIAN_PYTHON_PACKAGE_SUGGESTS "python3-matplotlib, sltune")
set(CPACK_COMPONENT_PYTHON_DESCRIPTION "Python client of sltuned (sltune.Client): sessions, patterns as NumPy arrays, decode and scan")
include(CPack)
