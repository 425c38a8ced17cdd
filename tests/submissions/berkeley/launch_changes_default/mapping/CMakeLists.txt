cmake_minimum_required(VERSION 3.0.2)
project(mapping)

find_package(catkin REQUIRED COMPONENTS
  rospy
  tf
  tf2_ros
  geometry_msgs
  sensor_msgs
  std_msgs
  visualization_msgs
)

catkin_package()

catkin_install_python(PROGRAMS src/mapping_node.py
  DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION}
)
