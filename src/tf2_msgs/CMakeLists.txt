# tf2_msgs/msg/TFMessage for environments without tf2_msgs (the PyPI Jazzy wheels lack it).
# The same interface as ros2/geometry2's tf2_msgs (one line over geometry_msgs/TransformStamped),
# so bags and tools see the same type name, definition and hash. Where a tf2_msgs is already
# installed (a native Jazzy install: /opt/ros/jazzy), this package builds and installs nothing,
# not even its ament index entry, so the system's tf2_msgs is the one found and imported.
cmake_minimum_required(VERSION 3.8)
project(tf2_msgs)

find_package(ament_cmake REQUIRED)

# A tf2_msgs installed in a prefix of the environment (AMENT_PREFIX_PATH, CMAKE_PREFIX_PATH) is
# the environment's, unless it is this package's own install (its marker file
# share/tf2_msgs/landair_tf2_msgs_compat, or this build's install prefix): then use it. No
# find_package here: it would import the targets this build defines.
set(_system_tf2_msgs "")
string(REPLACE ":" ";" _prefixes "$ENV{AMENT_PREFIX_PATH}:$ENV{CMAKE_PREFIX_PATH}")
get_filename_component(_own "${CMAKE_INSTALL_PREFIX}" REALPATH)
foreach(_p IN LISTS _prefixes)
  if(_p STREQUAL "")
    continue()
  endif()
  get_filename_component(_real "${_p}" REALPATH)
  if(NOT _real STREQUAL _own
     AND EXISTS "${_real}/share/tf2_msgs/package.xml"
     AND NOT EXISTS "${_real}/share/tf2_msgs/landair_tf2_msgs_compat")
    set(_system_tf2_msgs "${_real}")
    break()
  endif()
endforeach()
if(_system_tf2_msgs)
  message(STATUS "tf2_msgs: the environment has tf2_msgs in ${_system_tf2_msgs}; "
                 "building nothing")
  return()
endif()

find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TFMessage.msg"
  DEPENDENCIES geometry_msgs
)

# Marks this install as the stand-in (see above).
file(WRITE "${CMAKE_CURRENT_BINARY_DIR}/landair_tf2_msgs_compat"
     "tf2_msgs/msg/TFMessage built by landair for an environment without tf2_msgs\n")
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/landair_tf2_msgs_compat" DESTINATION share/tf2_msgs)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
