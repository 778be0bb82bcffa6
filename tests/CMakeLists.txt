# Every tests/<folder>/<name>_test.cpp is one GoogleTest executable <folder>_<name>_test
# (tests mirror the source tree, STYLE.md). Multi-process tests set their own TIMEOUT and
# each uses a DDS domain id of its own so `ctest -j` runs never meet.
find_package(GTest REQUIRED)

set(L2F_TEST_DATA_DIR ${CMAKE_CURRENT_SOURCE_DIR}/data)

# One DDS participant per process with its own CYCLONEDDS_URI, for the security and partition
# tests (tests/support/dds_probe.cpp).
add_executable(l2f-test-dds-probe support/dds_probe.cpp)
target_link_libraries(l2f-test-dds-probe PRIVATE l2f::common l2f::idl CLI11::CLI11)
set_target_properties(l2f-test-dds-probe PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)

function(l2f_add_test source)
  get_filename_component(folder ${source} DIRECTORY)
  get_filename_component(folder ${folder} NAME)
  get_filename_component(name ${source} NAME_WE)
  set(target ${folder}_${name})
  add_executable(${target} ${source})
  target_link_libraries(${target} PRIVATE l2f::common l2f::dds l2f::idl l2f::actor l2f::actor_dds l2f::learner
                        l2f::learner_dds l2f::evaluator l2f::evaluator_dds l2f::monitor l2f::monitor_dds l2f::export
                        l2f::follower_core l2f::follower l2f::follower_dds
                        GTest::gtest GTest::gtest_main)
  target_compile_definitions(${target} PRIVATE
    L2F_TEST_DATA_DIR="${L2F_TEST_DATA_DIR}"
    L2F_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
    L2F_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}"
    L2F_TEST_TOOL_DIR="${CMAKE_BINARY_DIR}/tests"
    L2F_C_COMPILER="${CMAKE_C_COMPILER}")
  add_dependencies(${target} l2f-test-dds-probe)
  set_target_properties(${target} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  add_test(NAME ${target} COMMAND ${target} WORKING_DIRECTORY ${CMAKE_BINARY_DIR})
  # A sanitized build runs several times slower: its multi-process tests get more time.
  if(L2F_SANITIZE)
    set_tests_properties(${target} PROPERTIES TIMEOUT 1200)
  else()
    set_tests_properties(${target} PROPERTIES TIMEOUT 300)
  endif()
  set(labels "")
  if(${target} IN_LIST L2F_SANITIZE_QUICK_TESTS)
    list(APPEND labels sanitize_quick)
  endif()
  if(${target} IN_LIST L2F_TSAN_TESTS)
    list(APPEND labels tsan)
  endif()
  if(labels)
    set_tests_properties(${target} PROPERTIES LABELS "${labels}")
  endif()
endfunction()

# The suites CI runs under ASan/UBSan (deploy/test.sh --sanitize-quick), beside the fuzz targets:
# those of every parser and validator of outside bytes and of the pure libraries they rest on.
# Why not all: the whole sanitized build (apps and multi-process suites too) takes about 30
# minutes on two cores, beyond CI's budget; deploy/test.sh --sanitize runs it.
set(L2F_SANITIZE_QUICK_TESTS
  idl_conversion_test idl_transitions_test
  learner_replay_buffer_test learner_checkpoint_test learner_service_test learner_td3_test
  common_config_test common_policy_test common_quadrotor_test common_environment_test common_mlp_test
  actor_policy_filter_test)
# The suites deploy/test.sh --tsan runs under ThreadSanitizer: the threaded parts of l2f (the
# update workers, the shutdown path, the learner's ingest and update loop) and the multi-process
# service tests (the service, a learner restart, the adversary), whose processes run their DDS
# listener threads beside l2f's. Debian's libddsc is
# not instrumented, so TSan sees its threads only through the pthread calls it intercepts;
# deploy/tsan.supp says which reports inside it are left out. Not in CI: the build takes about
# 20 minutes on two cores.
set(L2F_TSAN_TESTS common_mlp_test common_shutdown_test learner_td3_test learner_service_test
  learner_service_multiprocess_test learner_learner_restart_test learner_adversary_multiprocess_test
  follower_swap_test)

file(GLOB L2F_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*/*_test.cpp)
foreach(source ${L2F_TEST_SOURCES})
  l2f_add_test(${source})
endforeach()
add_custom_target(l2f-sanitize-quick DEPENDS ${L2F_SANITIZE_QUICK_TESTS})
add_custom_target(l2f-tsan DEPENDS ${L2F_TSAN_TESTS} l2f-learner l2f-actor l2f-evaluator)
