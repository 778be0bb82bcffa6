# A project outside l2f that uses an installed l2f (tests/export/install_test.cpp): find_package,
# a header exported from POLICY at build time, compiled as C99, and a C++ program linking the
# policy follower (l2f::follower).
cmake_minimum_required(VERSION 3.22)
project(l2f_consumer LANGUAGES C CXX)
set(CMAKE_C_STANDARD 99)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
find_package(l2f REQUIRED)
add_executable(consumer main.c)
target_compile_options(consumer PRIVATE -Wall -Wextra -Werror -pedantic)
l2f_export_header(TARGET consumer POLICY ${POLICY})

add_executable(follower_consumer follower.cpp)
target_compile_options(follower_consumer PRIVATE -Wall -Wextra -Werror -pedantic)
target_link_libraries(follower_consumer PRIVATE l2f::follower)
