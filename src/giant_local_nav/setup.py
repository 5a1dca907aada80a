"""ament_python package giant_local_nav: installable by colcon (ros2 run) and by pip (venv PATH)."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "giant_local_nav"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
        ("share/" + PACKAGE + "/config", glob("config/*.yaml")),
        ("share/" + PACKAGE + "/config/scenarios", glob("config/scenarios/*.yaml")),
        ("share/" + PACKAGE + "/models", glob(PACKAGE + "/models/*")),
        ("share/" + PACKAGE + "/launch", glob("launch/*.launch.py")),
    ],
    package_data={PACKAGE: ["models/*.onnx", "models/*.md", "models/*.json", "models/*.npz"]},
    include_package_data=True,
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="GIANT developers",
    maintainer_email="dev@giant-nav.example",
    description=(
        "GIANT learned local navigation policy (ONNX), training, baselines and evaluation."
    ),
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "local_nav_node = giant_local_nav.node:main",
            "giant_train = giant_local_nav.training.train:main",
            "giant_eval = giant_local_nav.evaluation.cli:main",
            "giant_bringup = giant_local_nav.bringup.cli:main",
        ],
        "giant_bench.sections": [
            "planner = giant_local_nav.bench.planner:run",
            "tracker = giant_local_nav.bench.tracker:run",
            "policy = giant_local_nav.bench.policy:run",
            "train = giant_local_nav.bench.train:run",
            "eval = giant_local_nav.bench.eval:run",
            "e2e = giant_local_nav.bench.e2e:run",
            "faults = giant_local_nav.bench.faults:run",
        ],
    },
)
