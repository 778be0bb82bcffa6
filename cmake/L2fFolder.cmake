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

# l2f_folder_library(<folder> [DEPS targets...]): the library l2f::<folder> from
# <folder>/src/*.cpp and <folder>/proto/*.proto (public headers in <folder>/include), and one
# executable per <folder>/apps/<name>.cpp, named <name> (e.g. learner/apps/l2f-train.cpp).
function(l2f_folder_library folder)
  cmake_parse_arguments(ARG "" "" "DEPS" ${ARGN})
  set(dir ${CMAKE_CURRENT_SOURCE_DIR})
  file(GLOB sources CONFIGURE_DEPENDS ${dir}/src/*.cpp)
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
  foreach(app ${apps})
    get_filename_component(name ${app} NAME_WE)
    add_executable(${name} ${app})
    target_link_libraries(${name} PRIVATE ${target} CLI11::CLI11)
  endforeach()
endfunction()
