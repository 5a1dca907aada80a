"""ament_python package giant_planner: installable by colcon (ros2 run) and by pip (venv PATH)."""

from setuptools import find_packages, setup

PACKAGE = "giant_planner"

setup(
    name=PACKAGE,
    version="0.2.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
    ],
    include_package_data=True,
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="GIANT developers",
    maintainer_email="dev@giant-nav.example",
    description=(
        "Global A* planner on nav_msgs/OccupancyGrid for GIANT."
    ),
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "planner_node = giant_planner.node:main",
        ],
    },
)
