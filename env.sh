# Source this file to use the workspace by hand:  source env.sh
# venv + colcon install tree + the executables on PATH + DDS on loopback.
_ws="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
source "$_ws/.venv/bin/activate"
source "$_ws/install/setup.bash"
export PATH="$_ws/install/sensorless_speed_ros/lib/sensorless_speed_ros:$_ws/install/sensorless_speed/lib/sensorless_speed:$PATH"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export RMW_IMPLEMENTATION=rmw_fastrtps_cpp
export MPLBACKEND=Agg
unset _ws
