"""ament_python package giant_local_nav: installable by colcon (ros2 run) and by pip (venv PATH)."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "giant_local_nav"

setup(
    name=PACKAGE,
    version="0.2.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
        ("share/" + PACKAGE + "/models", glob("giant_local_nav/models/*")),
    ],
    package_data={PACKAGE:
        ['models/*.onnx', 'models/*.md', 'models/*.json', 'models/*.npz', 'models/*.png'],
    },
    include_package_data=True,
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="GIANT developers",
    maintainer_email="dev@giant-nav.example",
    description=(
        "GIANT runtime: observation, ONNX policy, safety layer and local_nav_node (no "
        "torch)."
    ),
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "local_nav_node = giant_local_nav.node:main",
        ],
    },
)
