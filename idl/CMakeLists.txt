# l2f::idl: the DDS wire. idlc generates C types from idl/*.idl (one source of truth for every
# topic, extensibility explicit in each file); src/*.cpp converts them to and from the domain
# types (replay records, policy snapshots, run configuration), so nothing past the DDS adapters
# sees a generated type. ros2/ holds the ROS 2 .msg equivalent of the policy topic.
file(GLOB L2F_IDL_FILES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.idl)
idlc_generate(TARGET l2f_idl_types FILES ${L2F_IDL_FILES}
  DEFAULT_EXTENSIBILITY appendable WARNINGS no-implicit-extensibility)

file(GLOB L2F_IDL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(l2f_idl STATIC ${L2F_IDL_SOURCES})
add_library(l2f::idl ALIAS l2f_idl)
# The generated .c files are compiled into this library once (l2f_idl_types carries them as
# interface sources, which would otherwise be compiled again into every consumer).
get_target_property(L2F_IDL_GENERATED l2f_idl_types INTERFACE_SOURCES)
target_sources(l2f_idl PRIVATE ${L2F_IDL_GENERATED})
add_dependencies(l2f_idl l2f_idl_types_generate)
target_include_directories(l2f_idl PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(l2f_idl PUBLIC l2f::dds)
