# What `cmake --install build --prefix P` installs, and the CMake package (l2fConfig.cmake) that
# lets another project do find_package(l2f): the policy exporter, the wire (idl/*.idl, the ROS 2
# package, policy.proto, idl/WIRE.md), the Python reader, and the targets below.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

# The installed targets, exported as l2f::<name> (or their EXPORT_NAME: the follower's core is
# l2f::follower to a flight stack): adding a program or a library (with its public headers under
# <folder>/include, or those its L2F_INSTALL_HEADERS property names) to the install set is one
# more name in this list.
set(L2F_INSTALL_TARGETS l2f-export l2f_follower_core)

install(TARGETS ${L2F_INSTALL_TARGETS} EXPORT l2fTargets
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
# The public headers of the installed libraries (a program has none).
foreach(target ${L2F_INSTALL_TARGETS})
  get_target_property(type ${target} TYPE)
  if(NOT type STREQUAL "EXECUTABLE")
    get_target_property(headers ${target} L2F_INSTALL_HEADERS)
    if(headers)
      foreach(header ${headers})
        file(RELATIVE_PATH relative ${CMAKE_SOURCE_DIR} ${header})
        string(REGEX REPLACE "^[^/]+/include/" "" relative ${relative})
        get_filename_component(subdir ${relative} DIRECTORY)
        install(FILES ${header} DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/${subdir})
      endforeach()
    else()
      get_target_property(dir ${target} SOURCE_DIR)
      install(DIRECTORY ${dir}/include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
    endif()
  endif()
endforeach()
# The build's commit, which --version reads beside the program (l2f/version.hpp).
install(FILES ${CMAKE_RUNTIME_OUTPUT_DIRECTORY}/l2f-build-commit DESTINATION ${CMAKE_INSTALL_BINDIR} OPTIONAL)

set(L2F_INSTALL_DATADIR ${CMAKE_INSTALL_DATADIR}/l2f)
file(GLOB L2F_INSTALL_IDL ${CMAKE_SOURCE_DIR}/idl/*.idl)
install(FILES ${L2F_INSTALL_IDL} ${CMAKE_SOURCE_DIR}/idl/WIRE.md DESTINATION ${L2F_INSTALL_DATADIR}/idl)
install(DIRECTORY ${CMAKE_SOURCE_DIR}/idl/ros2/ DESTINATION ${L2F_INSTALL_DATADIR}/idl/ros2)
install(FILES ${CMAKE_SOURCE_DIR}/common/proto/policy.proto DESTINATION ${L2F_INSTALL_DATADIR}/proto)
install(PROGRAMS ${CMAKE_SOURCE_DIR}/export/python/l2f_policy.py DESTINATION ${L2F_INSTALL_DATADIR}/python)

set(L2F_INSTALL_CMAKEDIR ${CMAKE_INSTALL_LIBDIR}/cmake/l2f)
install(EXPORT l2fTargets NAMESPACE l2f:: DESTINATION ${L2F_INSTALL_CMAKEDIR})
configure_package_config_file(${CMAKE_SOURCE_DIR}/cmake/l2fConfig.cmake.in ${CMAKE_BINARY_DIR}/l2fConfig.cmake
  INSTALL_DESTINATION ${L2F_INSTALL_CMAKEDIR}
  PATH_VARS L2F_INSTALL_DATADIR)
write_basic_package_version_file(${CMAKE_BINARY_DIR}/l2fConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_BINARY_DIR}/l2fConfig.cmake ${CMAKE_BINARY_DIR}/l2fConfigVersion.cmake
  DESTINATION ${L2F_INSTALL_CMAKEDIR})
