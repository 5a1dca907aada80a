"""ament_python package giant_experiments:
installable by colcon (ros2 run) and by pip (venv PATH)."""

from setuptools import find_packages, setup

PACKAGE = "giant_experiments"

setup(
    name=PACKAGE,
    version="0.2.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
    ],
    package_data={PACKAGE: ["models/*.npz", "models/*.md"]},
    include_package_data=True,
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="GIANT developers",
    maintainer_email="dev@giant-nav.example",
    description=(
        "GIANT experiments: networks and PPO training (torch), the baselines, the "
        "evaluation harness and the results table."
    ),
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "giant_train = giant_experiments.training.train:main",
            "giant_eval = giant_experiments.evaluation.cli:main",
            "giant_curve = giant_experiments.training.curve:main",
        ],
    },
)
