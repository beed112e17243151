"""The ament layout as a ROS user meets it: colcon build, ament_index lookup, launch file, params files."""

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from amb_plant.params import flatten
from rostest import ROOT, log_of

COLCON = Path(sys.executable).with_name("colcon")


@pytest.fixture(scope="module")
def install(tmp_path_factory) -> Path:
    """`colcon build` of this package into a temporary prefix (isolated layout)."""
    base = tmp_path_factory.mktemp("colcon")
    cmd = [str(COLCON), "--log-base", str(base / "log"), "build", "--base-paths", str(ROOT),
           "--build-base", str(base / "build"), "--install-base", str(base / "install")]
    done = subprocess.run(cmd, cwd=base, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    return base / "install"


def test_colcon_installs_the_nodes_where_ros2_run_finds_them(install, procs, client, monkeypatch, tmp_path):
    prefix_dir = install / "amb_plant"
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(prefix_dir))
    from ament_index_python.packages import get_package_prefix, get_package_share_directory

    prefix = Path(get_package_prefix("amb_plant"))
    share = Path(get_package_share_directory("amb_plant"))
    for exe in ("plant", "controller", "amb"):
        assert os.access(prefix / "lib" / "amb_plant" / exe, os.X_OK), exe
    assert (share / "launch" / "touchdown.launch.py").is_file()
    assert (share / "config" / "nodes.yaml").is_file()
    site = next(prefix.glob("lib/python3*/site-packages"))
    # what sourcing the prefix's setup script does for Python, then `ros2 run amb_plant plant`, from elsewhere
    plant = procs.start([str(prefix / "lib" / "amb_plant" / "plant"), "--ros-args", "--params-file",
                         str(share / "config" / "nodes.yaml"), "-p", "mode:=internal", "-p", "sim.duration:=1000.0"],
                        "installed_plant", env={"PYTHONPATH": str(site), "AMENT_PREFIX_PATH": str(prefix_dir)},
                        cwd=tmp_path)
    wanted = {"/amb/sensor", "/amb/contact", "/amb/state", "/clock", "/amb/config"}

    def topics():
        names = {n for n, _ in client.node.get_topic_names_and_types()}
        return names if wanted <= names else None

    names = client.spin_until(topics, 60.0, f"topics {sorted(wanted)}")
    assert "/diagnostics" in names or plant.poll() is None, log_of(plant)
    services = {n for n, _ in client.node.get_service_names_and_types()}
    assert {"/plant/inject_shock", "/plant/contact_state", "/plant/reset", "/plant/pause"} <= services


def test_launch_file_starts_plant_and_controller():
    source = (ROOT / "launch" / "touchdown.launch.py").read_text()
    compile(source, "touchdown.launch.py", "exec")   # at least valid Python everywhere
    if importlib.util.find_spec("launch_ros") is None:
        pytest.skip("launch_ros is not installable from PyPI here; the launch file is tested where ROS 2 is installed")
    spec = importlib.util.spec_from_file_location("touchdown_launch", ROOT / "launch" / "touchdown.launch.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    from launch_ros.actions import Node

    nodes = [e for e in module.generate_launch_description().entities if isinstance(e, Node)]
    assert sorted(n.node_executable for n in nodes) == ["controller", "plant"]


def test_node_params_file_holds_the_case_study():
    nodes = yaml.safe_load((ROOT / "config" / "nodes.yaml").read_text())
    case = yaml.safe_load((ROOT / "config" / "case_study.yaml").read_text())
    assert flatten(nodes["/**"]["ros__parameters"]) == flatten(case)
    assert set(nodes) == {"/**", "plant", "controller"}
