# Benchmarks: each prints one JSON line of measured figures (never a timed test).
add_executable(l2f-bench-sim bench_sim.cpp)
target_link_libraries(l2f-bench-sim PRIVATE l2f::common CLI11::CLI11)
add_executable(l2f-bench-learner bench_learner.cpp)
target_link_libraries(l2f-bench-learner PRIVATE l2f::learner CLI11::CLI11)
add_executable(l2f-bench-dds bench_dds.cpp)
target_link_libraries(l2f-bench-dds PRIVATE l2f::idl l2f::learner l2f::learner_dds CLI11::CLI11)
add_executable(l2f-bench-follower bench_follower.cpp)
target_link_libraries(l2f-bench-follower PRIVATE l2f::follower_core l2f::common CLI11::CLI11)

# l2f-bench-export-c: the C inference call of `l2f-export --format c-header` on a real policy,
# beside the C++ follower on the same one. The header is generated at build time from the policy
# and compiled as C99 (-pedantic) in a translation unit of its own, as firmware compiles it, with
# the build's code-generation flags (-O3, -march=native when L2F_NATIVE), those the C++ follower
# gets, so that the two figures compare the code and not the flags.
set(L2F_BENCH_POLICY ${CMAKE_SOURCE_DIR}/tests/data/follower/precise-seed0.pb)
set(L2F_BENCH_HEADER_DIR ${CMAKE_CURRENT_BINARY_DIR}/export_c)
add_custom_command(OUTPUT ${L2F_BENCH_HEADER_DIR}/l2f_policy.h
  COMMAND ${CMAKE_COMMAND} -E make_directory ${L2F_BENCH_HEADER_DIR}
  COMMAND l2f-export --policy ${L2F_BENCH_POLICY} --format c-header --out ${L2F_BENCH_HEADER_DIR}/l2f_policy.h
  DEPENDS ${L2F_BENCH_POLICY} l2f-export
  COMMENT "l2f-export l2f_policy.h (precise-seed0.pb) for l2f-bench-export-c"
  VERBATIM)
add_library(l2f_bench_export_c STATIC bench_export_c.c ${L2F_BENCH_HEADER_DIR}/l2f_policy.h)
set_target_properties(l2f_bench_export_c PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
target_include_directories(l2f_bench_export_c PRIVATE ${L2F_BENCH_HEADER_DIR})
target_compile_options(l2f_bench_export_c PRIVATE -pedantic)
target_link_libraries(l2f_bench_export_c PRIVATE l2f_options PUBLIC m)
add_executable(l2f-bench-export-c bench_export_c.cpp)
target_compile_definitions(l2f-bench-export-c PRIVATE L2F_BENCH_POLICY="${L2F_BENCH_POLICY}")
target_link_libraries(l2f-bench-export-c PRIVATE l2f_bench_export_c l2f::follower CLI11::CLI11)
