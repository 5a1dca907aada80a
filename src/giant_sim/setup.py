"""ament_python package giant_sim: installable by colcon (ros2 run) and by pip (venv PATH)."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "giant_sim"

setup(
    name=PACKAGE,
    version="0.1.0",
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
        "Multi-robot differential-drive simulator (pymunk contacts, vectorised LiDAR) for GIANT."
    ),
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "sim_node = giant_sim.node:main",
            "giant_demo = giant_sim.demo:main",
            "giant_bench = giant_sim.bench_cli:main",
            "giant_record = giant_sim.record:main",
            "giant_topic = giant_sim.topic_tool:main",
        ],
        "giant_bench.sections": [
            "sim = giant_sim.bench:run",
        ],
    },
)
