# l2f::common: simulator, episodes, configuration, networks and helpers shared by every process.
# A pure library: it does not link DDS, so neither the simulator nor the networks carry DDS
# into the tests, the trainer or a flight stack. The DDS helpers (src/dds_*.cpp, the only files
# that include dds.h) are l2f::dds, which the transport adapters link.
file(GLOB L2F_COMMON_PROTOS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/proto/*.proto)
file(GLOB L2F_COMMON_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
file(GLOB L2F_DDS_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/dds_*.cpp)
list(REMOVE_ITEM L2F_COMMON_SOURCES ${L2F_DDS_SOURCES})

# The commit of the build beside the programs (l2f/version.hpp), rewritten at every build only
# when it changes (cmake/l2f_version.cmake); nothing is recompiled for a new commit.
add_custom_target(l2f_version_info ALL
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${CMAKE_SOURCE_DIR} -DOUT=${CMAKE_RUNTIME_OUTPUT_DIRECTORY}/l2f-build-commit
          -P ${CMAKE_SOURCE_DIR}/cmake/l2f_version.cmake
  BYPRODUCTS ${CMAKE_RUNTIME_OUTPUT_DIRECTORY}/l2f-build-commit
  COMMENT "l2f build commit"
  VERBATIM)

add_library(l2f_common STATIC ${L2F_COMMON_SOURCES})
add_library(l2f::common ALIAS l2f_common)
l2f_protobuf(l2f_common ${L2F_COMMON_PROTOS})
target_include_directories(l2f_common PUBLIC
  ${CMAKE_CURRENT_SOURCE_DIR}/include
  ${CMAKE_CURRENT_BINARY_DIR}
  ${CMAKE_CURRENT_BINARY_DIR}/proto)
target_link_libraries(l2f_common
  PUBLIC l2f_options Eigen3::Eigen protobuf::libprotobuf spdlog::spdlog Threads::Threads
         nlohmann_json::nlohmann_json CLI11::CLI11)
target_compile_definitions(l2f_common PRIVATE L2F_PROJECT_VERSION="${PROJECT_VERSION}")

add_library(l2f_dds STATIC ${L2F_DDS_SOURCES})
add_library(l2f::dds ALIAS l2f_dds)
target_link_libraries(l2f_dds PUBLIC l2f::common CycloneDDS::ddsc)
# The DDS participant factory finds deploy/cyclonedds/loopback.xml in the source tree when no
# installed copy and no CYCLONEDDS_URI exist (l2f/dds/config.hpp).
target_compile_definitions(l2f_dds PRIVATE L2F_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
