# Benchmarks: each prints one JSON line of measured figures (never a timed test).
add_executable(l2f-bench-sim bench_sim.cpp)
target_link_libraries(l2f-bench-sim PRIVATE l2f::common CLI11::CLI11)
add_executable(l2f-bench-learner bench_learner.cpp)
target_link_libraries(l2f-bench-learner PRIVATE l2f::learner CLI11::CLI11)
add_executable(l2f-bench-dds bench_dds.cpp)
target_link_libraries(l2f-bench-dds PRIVATE l2f::idl l2f::learner l2f::learner_dds CLI11::CLI11)
add_executable(l2f-bench-follower bench_follower.cpp)
target_link_libraries(l2f-bench-follower PRIVATE l2f::follower_core l2f::common CLI11::CLI11)
