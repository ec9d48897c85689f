<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypenamespace="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>sensorless_speed</name>
  <version>0.1.0</version>
  <description>ROS-free core: PMSM model, open-loop drive, scenarios, regressions and speed estimators
    after "Simplified Rotor Angular Velocity Estimation for a PMSM by Current and Voltage Measurements".</description>
  <maintainer email="maintainers@sensorless-speed.invalid">sensorless_speed maintainers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
