# The dvl_gapfill node as a ROS 2 package (ament_cmake): cargo builds the binary from the
# repository root (..), CMake installs it where `ros2 run dvl_gapfill dvl_gapfill` finds it
# (lib/dvl_gapfill/dvl_gapfill) with share/dvl_gapfill/{config,launch,models}; ament_package()
# adds package.xml and the ament index marker. In a workspace: `colcon build` (msg/ builds too).
#
# Cache variables (colcon build --cmake-args -DNAME=VALUE):
#   DVL_GAPFILL_CARGO_PROFILE  cargo profile: release (default) or dev
#   DVL_GAPFILL_CARGO_FEATURES cargo features, e.g. security (DDS Security; needs libssl-dev)
#   DVL_GAPFILL_CARGO_FLAGS    extra cargo flags (a CMake list), default --locked; offline: --frozen
#                              (the crates fetched beforehand with `cargo fetch --locked`)
#   DVL_GAPFILL_CARGO_TARGET_DIR  cargo's target dir: $CARGO_TARGET_DIR if set, else
#                              <build>/cargo_target (point it at the repository's target/ to reuse a build)
cmake_minimum_required(VERSION 3.8)
project(dvl_gapfill NONE)

find_package(ament_cmake REQUIRED)

get_filename_component(DVL_GAPFILL_REPO "${CMAKE_CURRENT_SOURCE_DIR}/.." ABSOLUTE)
find_program(CARGO_EXECUTABLE cargo HINTS "$ENV{HOME}/.cargo/bin" REQUIRED)

set(DVL_GAPFILL_CARGO_PROFILE "release" CACHE STRING "cargo profile: release or dev")
set(DVL_GAPFILL_CARGO_FEATURES "" CACHE STRING "cargo features of the dvl_gapfill package")
set(DVL_GAPFILL_CARGO_FLAGS "--locked" CACHE STRING "extra cargo flags (a list), e.g. --frozen to build offline")
if(DEFINED ENV{CARGO_TARGET_DIR} AND NOT "$ENV{CARGO_TARGET_DIR}" STREQUAL "")
  set(_default_target_dir "$ENV{CARGO_TARGET_DIR}")
else()
  set(_default_target_dir "${CMAKE_CURRENT_BINARY_DIR}/cargo_target")
endif()
set(DVL_GAPFILL_CARGO_TARGET_DIR "${_default_target_dir}" CACHE PATH "cargo target dir")

if(DVL_GAPFILL_CARGO_PROFILE STREQUAL "dev")
  set(_profile_dir "debug")
else()
  set(_profile_dir "${DVL_GAPFILL_CARGO_PROFILE}")
endif()
set(_features "")
if(NOT DVL_GAPFILL_CARGO_FEATURES STREQUAL "")
  set(_features --features "${DVL_GAPFILL_CARGO_FEATURES}")
endif()
set(DVL_GAPFILL_BINARY "${DVL_GAPFILL_CARGO_TARGET_DIR}/${_profile_dir}/dvl_gapfill")

# cargo decides what is out of date: the target runs on every build
add_custom_target(dvl_gapfill_cargo ALL
  COMMAND ${CMAKE_COMMAND} -E env "CARGO_TARGET_DIR=${DVL_GAPFILL_CARGO_TARGET_DIR}"
          "${CARGO_EXECUTABLE}" build --manifest-path "${DVL_GAPFILL_REPO}/Cargo.toml"
          --bin dvl_gapfill --profile "${DVL_GAPFILL_CARGO_PROFILE}" ${_features} ${DVL_GAPFILL_CARGO_FLAGS}
  WORKING_DIRECTORY "${DVL_GAPFILL_REPO}"
  BYPRODUCTS "${DVL_GAPFILL_BINARY}"
  COMMENT "cargo build of dvl_gapfill (${DVL_GAPFILL_CARGO_PROFILE}) into ${DVL_GAPFILL_CARGO_TARGET_DIR}"
  USES_TERMINAL
  VERBATIM)

install(PROGRAMS "${DVL_GAPFILL_BINARY}" DESTINATION lib/${PROJECT_NAME})
install(DIRECTORY "${DVL_GAPFILL_REPO}/config/" DESTINATION share/${PROJECT_NAME}/config)
install(DIRECTORY "${DVL_GAPFILL_REPO}/models/" DESTINATION share/${PROJECT_NAME}/models)
# the launch files: the Python one finds out itself that it is installed; the XML one gets
# from_package's default set to true in its installed copy
install(FILES "${DVL_GAPFILL_REPO}/launch_scripts/dvl_gapfill.launch.py" DESTINATION share/${PROJECT_NAME}/launch)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS "${DVL_GAPFILL_REPO}/launch_scripts/dvl_gapfill.launch.xml")
file(READ "${DVL_GAPFILL_REPO}/launch_scripts/dvl_gapfill.launch.xml" _launch_xml)
string(REPLACE "<arg name=\"from_package\" default=\"false\"/>" "<arg name=\"from_package\" default=\"true\"/>"
       _launch_xml "${_launch_xml}")
file(WRITE "${CMAKE_CURRENT_BINARY_DIR}/dvl_gapfill.launch.xml" "${_launch_xml}")
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/dvl_gapfill.launch.xml" DESTINATION share/${PROJECT_NAME}/launch)

ament_package()
