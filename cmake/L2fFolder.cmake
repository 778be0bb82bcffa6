# l2f_protobuf(<target> <proto files...>): compiles the .proto files into <target> with
# protoc -I common/proto -I <their folder>, so every file is known by its bare name
# ("config.proto"): imports across folders and the generated descriptors agree, and the
# headers are included as "config.pb.h".
function(l2f_protobuf target)
  set(out ${CMAKE_CURRENT_BINARY_DIR}/proto)
  file(MAKE_DIRECTORY ${out})
  set(generated)
  foreach(proto ${ARGN})
    get_filename_component(name ${proto} NAME_WE)
    get_filename_component(dir ${proto} DIRECTORY)
    add_custom_command(
      OUTPUT ${out}/${name}.pb.cc ${out}/${name}.pb.h
      COMMAND protobuf::protoc -I ${CMAKE_SOURCE_DIR}/common/proto -I ${dir} --cpp_out ${out} ${proto}
      DEPENDS ${proto} protobuf::protoc
      COMMENT "protoc ${name}.proto"
      VERBATIM)
    list(APPEND generated ${out}/${name}.pb.cc)
  endforeach()
  target_sources(${target} PRIVATE ${generated})
  target_include_directories(${target} PUBLIC ${out})
endfunction()

# l2f_folder_library(<folder> [DEPS targets...] [DDS_DEPS targets...]): the pure library
# l2f::<folder> from <folder>/src/*.cpp and <folder>/proto/*.proto (public headers in
# <folder>/include), the transport library l2f::<folder>_dds from <folder>/src/dds_*.cpp (the
# only files of the folder that may include DDS or generated IDL headers; it links l2f::<folder>,
# l2f::idl and DDS_DEPS), and one executable per <folder>/apps/<name>.cpp, named <name> (e.g.
# learner/apps/l2f-train.cpp), linking both. The pure library links no DDS: a DDS include in one
# of its files does not compile, which keeps transport behind the adapters.
function(l2f_folder_library folder)
  cmake_parse_arguments(ARG "" "" "DEPS;DDS_DEPS" ${ARGN})
  set(dir ${CMAKE_CURRENT_SOURCE_DIR})
  file(GLOB sources CONFIGURE_DEPENDS ${dir}/src/*.cpp)
  file(GLOB dds_sources CONFIGURE_DEPENDS ${dir}/src/dds_*.cpp)
  if(dds_sources)
    list(REMOVE_ITEM sources ${dds_sources})
  endif()
  file(GLOB protos CONFIGURE_DEPENDS ${dir}/proto/*.proto)
  file(GLOB apps CONFIGURE_DEPENDS ${dir}/apps/*.cpp)
  set(target l2f_${folder})
  if(sources OR protos)
    add_library(${target} STATIC ${sources})
    target_include_directories(${target} PUBLIC ${dir}/include ${CMAKE_CURRENT_BINARY_DIR}
                               ${CMAKE_CURRENT_BINARY_DIR}/proto)
    target_link_libraries(${target} PUBLIC l2f::common ${ARG_DEPS})
    if(protos)
      l2f_protobuf(${target} ${protos})
    endif()
  else()
    add_library(${target} INTERFACE)
    target_include_directories(${target} INTERFACE ${dir}/include)
    target_link_libraries(${target} INTERFACE l2f::common ${ARG_DEPS})
  endif()
  add_library(l2f::${folder} ALIAS ${target})
  set(app_libraries ${target})
  if(dds_sources)
    add_library(${target}_dds STATIC ${dds_sources})
    target_link_libraries(${target}_dds PUBLIC ${target} l2f::idl ${ARG_DDS_DEPS})
    add_library(l2f::${folder}_dds ALIAS ${target}_dds)
    list(APPEND app_libraries ${target}_dds)
  endif()
  foreach(app ${apps})
    get_filename_component(name ${app} NAME_WE)
    add_executable(${name} ${app})
    target_link_libraries(${name} PRIVATE ${app_libraries} CLI11::CLI11)
  endforeach()
endfunction()
