# The flight-stack side of the policy topic (issue 15).
# l2f::follower_core: gates, the tearing-free swap and inference (follower/core/*.cpp). It links
# neither Protobuf nor DDS, as a flight controller would not: it is built without l2f::common
# (so a .pb.h or DDS include there does not compile), and the check below fails the configure
# if its link interface ever gains them.
file(GLOB L2F_FOLLOWER_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/core/*.cpp)
add_library(l2f_follower_core STATIC ${L2F_FOLLOWER_CORE_SOURCES})
add_library(l2f::follower_core ALIAS l2f_follower_core)
target_include_directories(l2f_follower_core PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                                                 $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
# The build's warning and code-generation flags stay in this build; a flight stack that links
# the installed library (cmake/L2fInstall.cmake, as l2f::follower) gets C++20 and threads only.
target_compile_features(l2f_follower_core PUBLIC cxx_std_20)
target_link_libraries(l2f_follower_core PUBLIC $<BUILD_INTERFACE:l2f_options> Threads::Threads)
set_target_properties(l2f_follower_core PROPERTIES EXPORT_NAME follower
  L2F_INSTALL_HEADERS "${CMAKE_CURRENT_SOURCE_DIR}/include/l2f/follower/follower.hpp;${CMAKE_CURRENT_SOURCE_DIR}/include/l2f/follower/policy.hpp")
get_target_property(l2f_follower_core_links l2f_follower_core LINK_LIBRARIES)
foreach(forbidden protobuf ddsc CycloneDDS l2f::common l2f_common l2f::idl l2f::dds)
  foreach(link ${l2f_follower_core_links})
    if(link MATCHES "${forbidden}")
      message(FATAL_ERROR "l2f_follower_core links ${link}: it must link neither Protobuf nor DDS")
    endif()
  endforeach()
endforeach()

# l2f::follower: the flight loop on the simulator and the policy.pb conversion (src/*.cpp);
# l2f::follower_dds: the policy-topic subscriber and the heartbeat (src/dds_*.cpp);
# l2f-policy-follower (apps/).
l2f_folder_library(follower DEPS l2f::follower_core l2f::actor DDS_DEPS l2f::dds)

# A program of the core alone, linked against nothing else: it builds only if the core needs no
# Protobuf or DDS symbol, and runs as a test (it flies a synthetic policy).
if(L2F_BUILD_TESTS)
  enable_testing()
  add_executable(follower_core_standalone ${CMAKE_SOURCE_DIR}/tests/follower/core_standalone.cpp)
  target_link_libraries(follower_core_standalone PRIVATE l2f::follower_core)
  set_target_properties(follower_core_standalone PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  add_test(NAME follower_core_standalone COMMAND follower_core_standalone)
endif()
