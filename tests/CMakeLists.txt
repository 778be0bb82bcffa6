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
  target_link_libraries(${target} PRIVATE l2f::common l2f::idl l2f::learner l2f::actor l2f::evaluator
                        GTest::gtest GTest::gtest_main)
  target_compile_definitions(${target} PRIVATE
    L2F_TEST_DATA_DIR="${L2F_TEST_DATA_DIR}"
    L2F_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
    L2F_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}"
    L2F_TEST_TOOL_DIR="${CMAKE_BINARY_DIR}/tests")
  add_dependencies(${target} l2f-test-dds-probe)
  set_target_properties(${target} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  add_test(NAME ${target} COMMAND ${target} WORKING_DIRECTORY ${CMAKE_BINARY_DIR})
  set_tests_properties(${target} PROPERTIES TIMEOUT 300)
endfunction()

file(GLOB L2F_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*/*_test.cpp)
foreach(source ${L2F_TEST_SOURCES})
  l2f_add_test(${source})
endforeach()
