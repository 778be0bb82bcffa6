cmake_minimum_required(VERSION 3.22)
file(STRINGS ${CMAKE_CURRENT_SOURCE_DIR}/VERSION L2F_VERSION LIMIT_COUNT 1)
project(l2f VERSION ${L2F_VERSION} LANGUAGES C CXX)

# Options (prefix L2F_, see STYLE.md "Build").
option(L2F_NATIVE "Compile with -march=native (every speed target assumes it)" ON)
option(L2F_BUILD_TESTS "Build the GoogleTest suites" ON)
option(L2F_BUILD_BENCH "Build the benchmarks under bench/" ON)
option(L2F_WERROR "Treat warnings as errors" OFF)
option(L2F_BUILD_FUZZ "Build the libFuzzer targets under fuzz/ (clang only; see fuzz/run.sh)" OFF)
set(L2F_SANITIZE "" CACHE STRING "Sanitizers to enable, e.g. address,undefined")

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_CXX_FLAGS_RELEASE "-O3 -DNDEBUG")

find_package(Threads REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Protobuf REQUIRED)
find_package(spdlog REQUIRED)
find_package(CycloneDDS REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json REQUIRED)

# Common compile settings for every l2f target.
add_library(l2f_options INTERFACE)
target_compile_features(l2f_options INTERFACE cxx_std_20)
target_compile_options(l2f_options INTERFACE -Wall -Wextra)
# No contraction of a * b + c into one fused multiply-add: GCC contracts where it inlines, so the
# same simulator step could round differently at two call sites (a resumed episode replayed in
# the checkpoint loader must reach the saved state bit for bit). Eigen's GEMM kernels use FMA
# instructions explicitly and keep them.
target_compile_options(l2f_options INTERFACE -ffp-contract=off)
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 14)
  # Known GCC 12 false positives in inlined library code: -Wmaybe-uninitialized inside
  # avx512fintrin.h when Eigen vectorizes, and -Wrestrict in std::string (GCC bug 105329).
  target_compile_options(l2f_options INTERFACE -Wno-maybe-uninitialized -Wno-restrict)
endif()
if(L2F_WERROR)
  target_compile_options(l2f_options INTERFACE -Werror)
endif()
if(L2F_NATIVE)
  target_compile_options(l2f_options INTERFACE -march=native)
endif()
if(L2F_SANITIZE)
  target_compile_options(l2f_options INTERFACE -fsanitize=${L2F_SANITIZE} -fno-omit-frame-pointer)
  target_link_options(l2f_options INTERFACE -fsanitize=${L2F_SANITIZE})
endif()

if(L2F_BUILD_FUZZ)
  # Coverage instrumentation in every l2f library, so libFuzzer sees the parsers' branches.
  target_compile_options(l2f_options INTERFACE -fsanitize=fuzzer-no-link)
endif()

include(${CMAKE_SOURCE_DIR}/cmake/L2fFolder.cmake)
add_subdirectory(common)
add_subdirectory(idl)
add_subdirectory(learner)
add_subdirectory(monitor)
add_subdirectory(actor)
add_subdirectory(evaluator)
add_subdirectory(follower)
if(L2F_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(L2F_BUILD_FUZZ)
  add_subdirectory(fuzz)
endif()
if(L2F_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
