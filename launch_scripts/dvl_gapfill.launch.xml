<!-- Starts the dvl_gapfill node with the parameters file and a preset. Two forms:
     from_package:=true  the installed ROS 2 package (colcon build): node pkg/exec, config from find-pkg-share;
                         ros2 launch dvl_gapfill dvl_gapfill.launch.xml [preset:=water_linked_a50]
     from_package:=false by path (a plain cargo build), the source tree's config:
                         ros2 launch launch_scripts/dvl_gapfill.launch.xml [bin:=/path/to/dvl_gapfill] [preset:=...]
     The default is false here; the installed copy defaults to true (ros_package/CMakeLists.txt).
     The node parses its ros-args block (remaps, params files, parameter rules) like rcl.
     XML comments cannot hold a double hyphen, so the flags are not spelled out here. -->
<launch>
  <arg name="from_package" default="false"/>
  <arg name="root" default="$(dirname)/.."/>
  <arg name="bin" default="$(var root)/target/release/dvl_gapfill"/>
  <arg name="preset" default="teledyne_workhorse"/>
  <arg name="namespace" default=""/>
  <node pkg="dvl_gapfill" exec="dvl_gapfill" name="dvl_gapfill" namespace="/$(var namespace)" args="node" output="screen"
        if="$(var from_package)">
    <param from="$(find-pkg-share dvl_gapfill)/config/params.yaml"/>
    <param from="$(find-pkg-share dvl_gapfill)/config/presets/$(var preset).yaml"/>
  </node>
  <executable cmd="$(var bin) node --ros-args --params-file $(var root)/config/params.yaml --params-file $(var root)/config/presets/$(var preset).yaml -r __ns:=/$(var namespace)"
              name="dvl_gapfill" output="screen" unless="$(var from_package)"/>
</launch>
