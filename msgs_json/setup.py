"""ament_python packaging for colcon (ros2_ws/src links here); the venv uses the root pyproject.toml."""

from glob import glob

from setuptools import find_packages, setup

package_name = "msgs_json"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config",
         sorted(glob(package_name + "/config/*.json") + glob(package_name + "/config/*.xml"))),
    ],
    package_data={package_name: ["schemas/*.json", "config/*.json", "config/*.xml"]},
    include_package_data=True,
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="SocBots developers",
    maintainer_email="socbots@example.org",
    description=open("package.xml").read().split("<description>")[1].split("</description>")[0],
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
        ],
    },
)
