# l2f::common: simulator, episodes, configuration, networks and helpers shared by every process.
# Pure libraries: no DDS in the simulator, networks or configuration (the DDS helpers sit in
# their own files under src/dds_*.cpp and are the only ones that include dds.h).
file(GLOB L2F_COMMON_PROTOS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/proto/*.proto)
file(GLOB L2F_COMMON_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)

# The version and commit of the build (l2f/version.hpp), rewritten at every build only when the
# commit changes (cmake/l2f_version.cmake).
set(L2F_VERSION_CPP ${CMAKE_CURRENT_BINARY_DIR}/generated/l2f_version.cpp)
add_custom_target(l2f_version_info
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${CMAKE_SOURCE_DIR} -DVERSION=${PROJECT_VERSION} -DOUT=${L2F_VERSION_CPP}
          -P ${CMAKE_SOURCE_DIR}/cmake/l2f_version.cmake
  BYPRODUCTS ${L2F_VERSION_CPP}
  COMMENT "l2f version and commit"
  VERBATIM)

add_library(l2f_common STATIC ${L2F_COMMON_SOURCES} ${L2F_VERSION_CPP})
add_dependencies(l2f_common l2f_version_info)
add_library(l2f::common ALIAS l2f_common)
l2f_protobuf(l2f_common ${L2F_COMMON_PROTOS})
target_include_directories(l2f_common PUBLIC
  ${CMAKE_CURRENT_SOURCE_DIR}/include
  ${CMAKE_CURRENT_BINARY_DIR}
  ${CMAKE_CURRENT_BINARY_DIR}/proto)
target_link_libraries(l2f_common
  PUBLIC l2f_options Eigen3::Eigen protobuf::libprotobuf spdlog::spdlog Threads::Threads
         CycloneDDS::ddsc nlohmann_json::nlohmann_json CLI11::CLI11)
# The DDS participant factory finds deploy/cyclonedds/loopback.xml in the source tree when no
# installed copy and no CYCLONEDDS_URI exist (l2f/dds/config.hpp).
target_compile_definitions(l2f_common PRIVATE L2F_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
