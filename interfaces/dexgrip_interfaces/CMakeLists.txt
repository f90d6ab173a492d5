cmake_minimum_required(VERSION 3.8)
project(dexgrip_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TaxelArray.msg"
  "msg/TaxelGroundTruth.msg"
  "msg/ObjectGroundTruth.msg"
  "msg/AfferentSpikes.msg"
  "msg/FrictionEstimate.msg"
  "msg/SlipEstimate.msg"
  "msg/GraspState.msg"
  "msg/GripCommand.msg"
  "msg/ObjectPercept.msg"
  "msg/ObjectSpec.msg"
  "msg/MaterialRecord.msg"
  "msg/LastObject.msg"
  "srv/LookupMaterial.srv"
  "srv/UpdateMaterial.srv"
  "srv/GetLastObject.srv"
  "srv/SetLastObject.srv"
  "srv/ResetScene.srv"
  "action/Lift.action"
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
