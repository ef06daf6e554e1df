<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<!-- The ROS 2 manifest: colcon builds r4 with the CMakeLists.txt beside it
     (which runs cargo), and packages that <depend> on r4 find it with
     find_package(r4 CONFIG) -> r4::r4. Without ROS 2 the same CMakeLists.txt
     builds and installs with plain CMake. -->
<package format="3">
  <name>r4</name>
  <version>0.1.0</version>
  <description>Reward models learned from ordinal ratings of trajectories (R4): a heap-free C/C++ reward for control loops</description>
  <maintainer email="maintainers@r4.invalid">r4 maintainers</maintainer>
  <license>MIT OR Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <build_depend>cargo</build_depend>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
