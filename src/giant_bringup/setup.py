"""ament_python package giant_bringup: installable by colcon (ros2 run) and by pip (venv PATH)."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "giant_bringup"

setup(
    name=PACKAGE,
    version="0.2.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
        ("share/" + PACKAGE + "/launch", glob("launch/*.launch.py")),
    ],
    include_package_data=True,
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="GIANT developers",
    maintainer_email="dev@giant-nav.example",
    description=(
        "Whole-stack tools for GIANT: giant_bringup and the launch file, giant_bench, "
        "fault injection, MCAP recording and topic tools."
    ),
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "giant_bringup = giant_bringup.stack.cli:main",
            "giant_bench = giant_bringup.bench.cli:main",
            "giant_record = giant_bringup.record:main",
            "giant_topic = giant_bringup.topic_tool:main",
        ],
        "giant_bench.sections": [
            "sim = giant_bringup.bench.sim:run",
            "planner = giant_bringup.bench.planner:run",
            "tracker = giant_bringup.bench.tracker:run",
            "policy = giant_bringup.bench.policy:run",
            "train = giant_bringup.bench.train:run",
            "eval = giant_bringup.bench.eval:run",
            "e2e = giant_bringup.bench.e2e:run",
            "faults = giant_bringup.bench.faults:run",
        ],
    },
)
