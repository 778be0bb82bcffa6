# ROS 2 interface package "l2f": generates l2f/msg/PolicySnapshot from msg/PolicySnapshot.msg
# (the same message as idl/policy.idl, field for field: tests/idl/ros2_msg_test.cpp). Build it in
# a ROS 2 workspace (colcon build --packages-select l2f with this folder under src/); l2f's own
# build does not include it (no ROS 2 on the build machines).
cmake_minimum_required(VERSION 3.8)
project(l2f)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME} "msg/PolicySnapshot.msg")

ament_export_dependencies(rosidl_default_runtime)
ament_package()
