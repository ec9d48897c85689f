import glob
import os

from setuptools import find_packages, setup

package_name = "sensorless_speed_ros"
# The workspace's params files (config/ at the repository root) are installed
# into share/, so that `ros2 run` finds them in any workspace layout.
_here = os.path.dirname(os.path.abspath(__file__))
_config = sorted(glob.glob(os.path.join(_here, "..", "..", "config", "*.yaml")))

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", [os.path.relpath(c, _here) for c in _config]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="sensorless_speed maintainers",
    maintainer_email="maintainers@sensorless-speed.invalid",
    description="ROS 2 nodes and tools of the sensorless PMSM speed estimation suite",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "motor_sim = sensorless_speed_ros.nodes.motor_sim:main",
            "speed_estimator = sensorless_speed_ros.nodes.speed_estimator:main",
            "speed_estimator_managed = sensorless_speed_ros.nodes.speed_estimator_managed:main",
            "bag_recorder = sensorless_speed_ros.nodes.bag_recorder:main",
            "bag_player = sensorless_speed_ros.nodes.bag_player:main",
            "speed_validate = sensorless_speed_ros.cli.speed_validate:main",
            "sensorless_demo = sensorless_speed_ros.cli.sensorless_demo:main",
            "speed_compare = sensorless_speed_ros.cli.compare:main",
            "bag_reindex = sensorless_speed_ros.cli.bag_reindex:main",
            "motor_identify = sensorless_speed_ros.cli.motor_identify:main",
            "encoder_guard = sensorless_speed_ros.nodes.encoder_guard:main",
        ],
    },
)
