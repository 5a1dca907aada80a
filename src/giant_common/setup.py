"""ament_python package giant_common: installable by colcon (ros2 run) and by pip (venv PATH)."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "giant_common"

setup(
    name=PACKAGE,
    version="0.2.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
        ("share/" + PACKAGE + "/config", glob("config/*.yaml")),
        ("share/" + PACKAGE + "/config/scenarios", glob("config/scenarios/*.yaml")),
    ],
    include_package_data=True,
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="GIANT developers",
    maintainer_email="dev@giant-nav.example",
    description=(
        "Common base of the GIANT stack: one configuration loader, the robot constants, "
        "ROS helpers (QoS, namespaces, node main, executor), atomic writes, DDS domain "
        "claims."
    ),
    license="Apache-2.0",
)
