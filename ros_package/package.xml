<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>dvl_gapfill</name>
  <version>0.1.0</version>
  <description>Fills missing Doppler Velocity Log beams with physics-constrained LSTMs and publishes a completed twist with honest covariance (the node, in Rust; built by cargo through CMakeLists.txt here).</description>
  <maintainer email="dvl_gapfill@example.com">dvl_gapfill maintainers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <!-- the Rust toolchain (>= 1.89; rustup if the distribution's is older) -->
  <buildtool_depend>cargo</buildtool_depend>

  <!-- the interface package of this repository (msg/): its types, for the node's peers -->
  <depend>dvl_gapfill_msgs</depend>

  <!-- for the launch files in share/dvl_gapfill/launch -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
