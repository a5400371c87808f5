"""Packaging that rosdep accepts: every package.xml key resolves (a workspace package, a key of the
shipped rosdep YAML, or a rosdistro key from tests/data/rosdistro_keys.txt), every import is declared,
test libraries are test dependencies only, and there is a LICENSE."""
import ast
import re
import sys
import tomllib
import xml.etree.ElementTree as ET

import yaml

from graph import REPO

PACKAGES = ["msgs_json", "sim_bridge", "learner_nodes", "robot_nodes", "socbots_tools"]
PACKAGE_ROOTS = {p: REPO / p for p in PACKAGES} | {"socbots_tools": REPO / "scripts" / "socbots_tools"}
ROSDEP_YAML = REPO / "ros2_ws" / "rosdep" / "socbots.yaml"
DEP_TAGS = ("depend", "exec_depend", "build_depend", "buildtool_depend", "test_depend", "build_export_depend")
# the rosdep key that provides each third-party import (ROS message and library packages are their own key)
IMPORT_KEYS = {
    "numpy": "python3-numpy", "matplotlib": "python3-matplotlib", "PIL": "python3-pil", "tqdm": "python3-tqdm",
    "rosbags": "python3-rosbags-pip", "jsonschema": "python3-jsonschema", "pymunk": "python3-pymunk-pip",
    "yaml": "python3-yaml", "imageio_ffmpeg": "python3-imageio-ffmpeg-pip", "foxglove": "python3-foxglove-sdk-pip",
    "numba": "python3-numba", "ray": "python3-ray-pip", "jsonschema_rs": "python3-jsonschema-rs-pip",
}
# `socbots bench --profile` only: a test/dev extra (pyproject), and the command says so if it is missing
ALLOWED_UNDECLARED = {("socbots_tools", "pyinstrument")}


def rosdistro_keys() -> set[str]:
    lines = (REPO / "tests" / "data" / "rosdistro_keys.txt").read_text().splitlines()
    return {ln.strip() for ln in lines if ln.strip() and not ln.startswith("#")}


def package_deps(pkg: str) -> dict[str, set[str]]:
    root = ET.parse(PACKAGE_ROOTS[pkg] / "package.xml").getroot()
    return {tag: {e.text.strip() for e in root.findall(tag)} for tag in DEP_TAGS}


def imports_of(pkg: str) -> set[str]:
    mods = set()
    for f in (PACKAGE_ROOTS[pkg] / pkg).rglob("*.py"):
        for n in ast.walk(ast.parse(f.read_text())):
            if isinstance(n, ast.Import):
                mods |= {a.name.split(".")[0] for a in n.names}
            elif isinstance(n, ast.ImportFrom) and n.level == 0 and n.module:
                mods.add(n.module.split(".")[0])
    return {m for m in mods if m not in sys.stdlib_module_names}


def test_every_package_xml_key_resolves():
    shipped = set(yaml.safe_load(ROSDEP_YAML.read_text()))
    known = rosdistro_keys()
    for pkg in PACKAGES:
        for tag, keys in package_deps(pkg).items():
            for key in keys:
                assert key in PACKAGES or key in shipped or key in known, \
                    f"{pkg}/package.xml <{tag}>{key}</{tag}>: no rosdep key (not a workspace package, not in " \
                    f"{ROSDEP_YAML.relative_to(REPO)}, not in tests/data/rosdistro_keys.txt)"
    assert "python3-pymunk-pip" in shipped and "python3-pymunk" not in known


def test_shipped_rosdep_keys_install_from_pip_and_are_not_rosdistro_keys():
    data = yaml.safe_load(ROSDEP_YAML.read_text())
    known = rosdistro_keys()
    for key, rules in data.items():
        assert key not in known, f"{key} is a rosdistro key: use it from there instead of shipping it"
        assert key.endswith("-pip") and rules["ubuntu"]["pip"]["packages"], key
    readme = (REPO / "README.md").read_text()
    assert "ros2_ws/rosdep/socbots.yaml" in readme and "sources.list.d" in readme, \
        "the README must say how to register the shipped rosdep YAML"


def test_every_import_is_declared_in_the_package_xml():
    for pkg in PACKAGES:
        declared = package_deps(pkg)["exec_depend"] | package_deps(pkg)["depend"]
        for mod in sorted(imports_of(pkg) - {pkg}):
            key = IMPORT_KEYS.get(mod, mod)
            if (pkg, mod) in ALLOWED_UNDECLARED:
                continue
            assert key in declared, f"{pkg} imports {mod} but its package.xml has no <exec_depend>{key}</exec_depend>"


def test_test_libraries_are_test_dependencies_only():
    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    runtime = " ".join(project["dependencies"])
    for lib in ("mcap", "pytest", "hypothesis", "colcon"):
        assert not re.search(rf"(^|\s|\"){lib}", runtime), f"{lib} is a runtime dependency in pyproject.toml"
    assert any(d.startswith("mcap") for d in project["optional-dependencies"]["test"])
    assert "imageio>" not in runtime and any(d.startswith("imageio-ffmpeg") for d in project["dependencies"])
    for pkg in PACKAGES:
        deps = package_deps(pkg)
        assert "python3-pytest" in deps["test_depend"] and "python3-pytest" not in deps["exec_depend"], pkg
    assert "apt-get" not in (REPO / "scripts" / "setup").read_text()


def test_license_file_is_apache_2_and_every_package_says_so():
    text = (REPO / "LICENSE").read_text()
    assert "Apache License" in text and "Version 2.0, January 2004" in text
    for pkg in PACKAGES:
        assert ET.parse(PACKAGE_ROOTS[pkg] / "package.xml").getroot().findtext("license") == "Apache-2.0", pkg
