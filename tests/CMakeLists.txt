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

# Scratch directories that go when their test passes (tests/support/scratch_directory.hpp); an
# object library so that its listener's registration is linked into every test.
add_library(l2f_test_scratch OBJECT support/scratch_directory.cpp)
target_link_libraries(l2f_test_scratch PRIVATE GTest::gtest)

function(l2f_add_test source)
  get_filename_component(folder ${source} DIRECTORY)
  get_filename_component(folder ${folder} NAME)
  get_filename_component(name ${source} NAME_WE)
  set(target ${folder}_${name})
  add_executable(${target} ${source} $<TARGET_OBJECTS:l2f_test_scratch>)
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
  common_dense_kernel_test
  actor_policy_filter_test)
# The suites deploy/test.sh --tsan runs under ThreadSanitizer: the threaded parts of l2f (the
# update workers, the shutdown path, the learner's ingest and update loop, the readers'
# listeners: arrivals and writer GUIDs recorded on Cyclone's thread) and the multi-process
# service tests (the service, a learner restart, the adversary), whose processes run their DDS
# listener threads beside l2f's. Debian's libddsc is not instrumented, so TSan sees its threads
# only through the pthread calls it intercepts; deploy/tsan.supp says which reports inside it are
# left out. Not in CI: the build takes about 20 minutes on two cores.
set(L2F_TSAN_TESTS common_mlp_test common_shutdown_test learner_td3_test learner_service_test
  learner_service_multiprocess_test learner_learner_restart_test learner_adversary_multiprocess_test
  follower_swap_test learner_dds_learner_test actor_dds_policy_source_test common_dds_loopback_test)

file(GLOB L2F_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*/*_test.cpp)
foreach(source ${L2F_TEST_SOURCES})
  l2f_add_test(${source})
endforeach()
# The ROS 2 interface (tests/idl/ros2/interface_test.cpp, target ros2_interface_test): ROS 2's own
# generators (Debian's rosidl-tools, the rosidl runtime and introspection type support) make the
# C++ message of idl/ros2/l2f/msg/PolicySnapshot.msg at build time. Without them (a machine that
# skipped deploy/setup.sh) the suite is left out with a note.
find_program(L2F_ROSIDL rosidl)
find_path(L2F_ROSIDL_INCLUDE_ROOT rosidl_typesupport_introspection_cpp/rosidl_typesupport_introspection_cpp/message_introspection.hpp)
find_library(L2F_ROSIDL_INTROSPECTION_CPP rosidl_typesupport_introspection_cpp)
find_library(L2F_ROSIDL_RUNTIME_C rosidl_runtime_c)
# The generators are separate packages (rosidl-generator-c-cpp, and python3-empy for its
# templates) that rosidl-tools does not pull in: generate the message once here, so that a
# machine without them leaves the suite out instead of failing the build.
set(L2F_ROSIDL_GENERATES FALSE)
if(L2F_ROSIDL)
  set(l2f_rosidl_probe ${CMAKE_CURRENT_BINARY_DIR}/ros2_interface_probe)
  file(REMOVE_RECURSE ${l2f_rosidl_probe})
  execute_process(COMMAND ${L2F_ROSIDL} generate -o ${l2f_rosidl_probe} -t cpp -ts introspection_cpp l2f
                          ${CMAKE_SOURCE_DIR}/idl/ros2/l2f:msg/PolicySnapshot.msg
                  RESULT_VARIABLE l2f_rosidl_status OUTPUT_QUIET ERROR_VARIABLE l2f_rosidl_error)
  file(REMOVE_RECURSE ${l2f_rosidl_probe})
  if(l2f_rosidl_status EQUAL 0)
    set(L2F_ROSIDL_GENERATES TRUE)
  else()
    string(STRIP "${l2f_rosidl_error}" l2f_rosidl_error)
    string(REGEX REPLACE "^.*\n" "" l2f_rosidl_error "${l2f_rosidl_error}")
    message(STATUS "rosidl generate fails here: ${l2f_rosidl_error}")
  endif()
endif()
if(L2F_ROSIDL AND L2F_ROSIDL_GENERATES AND L2F_ROSIDL_INCLUDE_ROOT AND L2F_ROSIDL_INTROSPECTION_CPP AND L2F_ROSIDL_RUNTIME_C)
  set(ros2_generated ${CMAKE_CURRENT_BINARY_DIR}/ros2_interface)
  set(ros2_msg ${CMAKE_SOURCE_DIR}/idl/ros2/l2f/msg/PolicySnapshot.msg)
  set(ros2_type_support ${ros2_generated}/include/l2f/msg/detail/policy_snapshot__type_support.cpp)
  add_custom_command(OUTPUT ${ros2_generated}/include/l2f/msg/policy_snapshot.hpp ${ros2_type_support}
    COMMAND ${CMAKE_COMMAND} -E rm -rf ${ros2_generated}
    COMMAND ${L2F_ROSIDL} generate -o ${ros2_generated}/out -t cpp -ts introspection_cpp l2f
            ${CMAKE_SOURCE_DIR}/idl/ros2/l2f:msg/PolicySnapshot.msg
    COMMAND ${CMAKE_COMMAND} -E copy_directory ${ros2_generated}/out/cpp/msg ${ros2_generated}/include/l2f/msg
    COMMAND ${CMAKE_COMMAND} -E copy_directory ${ros2_generated}/out/introspection_cpp/msg ${ros2_generated}/include/l2f/msg
    DEPENDS ${ros2_msg}
    COMMENT "rosidl generate: the ROS 2 message of idl/ros2/l2f/msg/PolicySnapshot.msg")
  l2f_add_test(${CMAKE_CURRENT_SOURCE_DIR}/idl/ros2/interface_test.cpp)
  target_sources(ros2_interface_test PRIVATE ${ros2_type_support})
  # ROS 2's generated code is not held to this project's warnings.
  set_source_files_properties(${ros2_type_support} PROPERTIES COMPILE_OPTIONS "-w")
  target_include_directories(ros2_interface_test SYSTEM PRIVATE ${ros2_generated}/include
    ${L2F_ROSIDL_INCLUDE_ROOT}/rosidl_runtime_cpp ${L2F_ROSIDL_INCLUDE_ROOT}/rosidl_runtime_c
    ${L2F_ROSIDL_INCLUDE_ROOT}/rosidl_typesupport_interface ${L2F_ROSIDL_INCLUDE_ROOT}/rosidl_typesupport_introspection_cpp
    ${L2F_ROSIDL_INCLUDE_ROOT}/rosidl_typesupport_introspection_c)
  target_link_libraries(ros2_interface_test PRIVATE ${L2F_ROSIDL_INTROSPECTION_CPP} ${L2F_ROSIDL_RUNTIME_C})
else()
  message(STATUS "ROS 2 interface generators not found (rosidl-tools, rosidl-generator-c-cpp, python3-empy, librosidl-typesupport-introspection-c-cpp-dev): "
                 "ros2_interface_test is left out")
endif()

add_custom_target(l2f-sanitize-quick DEPENDS ${L2F_SANITIZE_QUICK_TESTS})
add_custom_target(l2f-tsan DEPENDS ${L2F_TSAN_TESTS} l2f-learner l2f-actor l2f-evaluator)
