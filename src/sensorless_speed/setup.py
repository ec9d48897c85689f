from setuptools import find_packages, setup

package_name = "sensorless_speed"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools", "numpy", "scipy"],
    zip_safe=True,
    maintainer="sensorless_speed maintainers",
    maintainer_email="maintainers@sensorless-speed.invalid",
    description="ROS-free core of the sensorless PMSM speed estimation suite",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "sensorless_reproduce = sensorless_speed.reproduce:main",
        ],
    },
)
