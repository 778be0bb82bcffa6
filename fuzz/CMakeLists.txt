# libFuzzer targets for every parser of external bytes (option L2F_BUILD_FUZZ, clang only; build
# in a directory of its own with ASan and UBSan; fuzz/run.sh configures build-fuzz/ so).
# Each fuzz/<name>.cpp is one executable <name> in build-fuzz/bin; fuzz/corpus/<name>/ holds its
# corpus, kept in the repository (fuzz/run.sh merges what a run finds back into it).
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "L2F_BUILD_FUZZ needs clang (libFuzzer): CC=clang-14 CXX=clang++-14")
endif()
file(GLOB L2F_FUZZ_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_*.cpp)
# Each links only what it parses with (the policy filter is in l2f::actor, checkpoints in
# l2f::learner).
set(L2F_FUZZ_DEPS_fuzz_cdr_policy l2f::actor)
set(L2F_FUZZ_DEPS_fuzz_checkpoint l2f::learner)
foreach(source ${L2F_FUZZ_SOURCES})
  get_filename_component(name ${source} NAME_WE)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE l2f::common l2f::idl ${L2F_FUZZ_DEPS_${name}})
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
endforeach()

# The seed corpus generator (not a fuzz target).
add_executable(l2f-fuzz-make-seeds make_seeds.cpp)
target_link_libraries(l2f-fuzz-make-seeds PRIVATE l2f::common l2f::idl l2f::learner l2f::actor CLI11::CLI11)
target_compile_definitions(l2f-fuzz-make-seeds PRIVATE L2F_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
