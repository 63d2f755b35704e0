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

find_package(OpenCV 4 REQUIRED COMPONENTS core)
find_package(OpenBLAS CONFIG REQUIRED)  # the bench's sgemm yardsticks
find_package(Eigen3 3.3 CONFIG REQUIRED)  # core's tile products (see core/src/gemm.h)
find_package(nlohmann_json 3 CONFIG REQUIRED)

# Installed files belong to the `daemon` component (the sltune package) unless
# they name another (clients/python: `python`, the python3-sltune package).
set(CMAKE_INSTALL_DEFAULT_COMPONENT_NAME daemon)

add_subdirectory(core)
add_subdirectory(devices)
add_subdirectory(proto)
add_subdirectory(server)
add_subdirectory(clients)
# Not with SLTUNE_FUZZ: the harnesses' tree builds only what they link.
if(NOT SLTUNE_FUZZ)
  add_subdirectory(clients/python)
endif()

if(SLTUNE_FUZZ)
  add_subdirectory(tests/fuzz)
endif()

if(SLTUNE_BUILD_TESTS)
  enable_testing()
  find_package(GTest CONFIG REQUIRED)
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
