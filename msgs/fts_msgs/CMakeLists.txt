cmake_minimum_required(VERSION 3.8)
project(fts_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

# Keep this list in the same order as msg/ (the Rust crate reads msg/ itself).
rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/ScanInfo.msg"
  "msg/Surface.msg"
  "msg/Edge.msg"
  "msg/Vertex.msg"
  "msg/FeatureMap.msg"
  "msg/Correspondence.msg"
  "msg/FeaturePoint.msg"
  "msg/CandidateScore.msg"
  "msg/ModelMatch.msg"
  "msg/DockingState.msg"
  "msg/LinkClearance.msg"
  "msg/ObstacleReport.msg"
  "msg/TrajectoryVerdict.msg"
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
