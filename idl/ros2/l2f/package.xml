<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<!-- The ROS 2 interface package of l2f's policy topic: l2f/msg/PolicySnapshot, the ROS 2 form of
     idl/policy.idl (DDS topic rt/l2f/policy = ROS 2 topic /l2f/policy). Built by colcon in a ROS 2
     workspace, not by l2f's own build (README "Flight stacks and ROS 2"). -->
<package format="3">
  <name>l2f</name>
  <version>0.1.0</version>
  <description>l2f policy snapshot message (quadrotor control policies trained with TD3 from a constant reward)</description>
  <maintainer email="l2f@example.invalid">l2f</maintainer>
  <!-- The repository states no license yet; set this when it does. -->
  <license>Unspecified</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>
  <exec_depend>rosidl_default_runtime</exec_depend>
  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
