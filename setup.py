"""ament_python package amb_plant (also pip-installable: `pip install .` gives the `amb` command)."""

from glob import glob

from setuptools import setup

package_name = "amb_plant"

setup(
    name=package_name,
    version="0.1.0",
    packages=["amb_plant", "amb_controller"],
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="amb_plant maintainers",
    maintainer_email="maintainers@amb-plant.invalid",
    description="Magnetic-bearing touchdown HIL emulator over ROS 2",
    license="Apache-2.0",
    python_requires=">=3.10",
    entry_points={
        "console_scripts": [
            "amb = amb_plant.cli:main",
        ],
    },
)
