# Message-only subset of ROS 2's tf2_msgs (geometry2), for the PyPI wheel set,
# which has no tf2_msgs wheel. Built by tests/setup_ros_venv.sh only when
# tf2_msgs is not importable (a sourced ROS 2 install already has the real one).
# The .msg definitions are identical to upstream, so the DDS type name and the
# CDR layout are the same.
cmake_minimum_required(VERSION 3.8)
project(tf2_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TF2Error.msg"
  "msg/TFMessage.msg"
  DEPENDENCIES geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
