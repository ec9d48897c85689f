<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypenamespace="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>sensorless_speed_ros</name>
  <version>0.1.0</version>
  <description>ROS 2 nodes of the sensorless PMSM speed estimation suite: motor_sim, speed_estimator,
    bag_recorder, bag_player, and the speed_validate and sensorless_demo command-line tools.</description>
  <maintainer email="maintainers@sensorless-speed.invalid">sensorless_speed maintainers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>sensorless_speed</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
