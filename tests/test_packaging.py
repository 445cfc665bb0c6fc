"""Packaging checks: every src/ package is a well-formed ament_python package, and colcon builds them all.

The manifests are read as text (no import of the packages), so these checks pass whatever state the
modules behind the entry points are in.
"""

import ast
import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SRC = REPO / "src"

# package -> console_scripts it must declare (the ROS executables and the quad CLI).
ENTRY_POINTS = {
    "quad_common": [],
    "quad_plant": ["plant_node = quad_plant.plant_node:main"],
    "quad_reference": ["reference_node = quad_reference.reference_node:main"],
    "quad_altitude_ctrl": ["altitude_node = quad_altitude_ctrl.altitude_node:main"],
    "quad_position_ctrl": ["position_node = quad_position_ctrl.position_node:main"],
    "quad_attitude_ctrl": ["attitude_node = quad_attitude_ctrl.attitude_node:main"],
    "quad_observer": ["observer_node = quad_observer.observer_node:main"],
    "quad_recording": ["recorder_node = quad_recording.recorder_node:main"],
    "quad_bringup": [],
    "quad_studies": [],
    "quad_cli": ["quad = quad_cli.cli:main"],
    "quad_viz": ["scene_node = quad_viz.scene_node:main", "live_bridge = quad_viz.bridge:main"],
}
PACKAGES = sorted(ENTRY_POINTS)


def _manifest(pkg: str) -> ET.Element:
    return ET.parse(SRC / pkg / "package.xml").getroot()


def _setup_kwargs(pkg: str) -> dict[str, ast.expr]:
    """Keyword arguments of the setup(...) call in src/<pkg>/setup.py, as AST nodes."""
    tree = ast.parse((SRC / pkg / "setup.py").read_text())
    calls = [
        n for n in ast.walk(tree)
        if isinstance(n, ast.Call) and isinstance(n.func, ast.Name) and n.func.id == "setup"
    ]
    assert len(calls) == 1, f"{pkg}/setup.py: expected one setup(...) call"
    return {kw.arg: kw.value for kw in calls[0].keywords if kw.arg}


def test_package_set_is_complete():
    found = sorted(p.parent.name for p in SRC.glob("*/package.xml"))
    assert found == PACKAGES


@pytest.mark.parametrize("pkg", PACKAGES)
def test_manifest(pkg):
    root = _manifest(pkg)
    assert root.tag == "package" and root.get("format") == "3"
    assert root.findtext("name") == pkg
    assert root.findtext("export/build_type") == "ament_python"
    assert root.findtext("version") and root.findtext("license") and root.find("maintainer").get("email")
    exec_deps = {e.text for e in root.findall("exec_depend")}
    assert "python3-pytest" in {e.text for e in root.findall("test_depend")}
    if pkg != "quad_common":
        assert "quad_common" in exec_deps
    if pkg == "quad_cli":  # the top of the package graph: everything is beneath it
        assert set(PACKAGES) - {pkg} <= _project_deps_closure(pkg)
    if pkg != "quad_common":  # every node package talks ROS
        assert "rclpy" in exec_deps


def _project_deps(pkg: str) -> set[str]:
    return {e.text for e in _manifest(pkg).findall("exec_depend")} & set(PACKAGES)


def _project_deps_closure(pkg: str) -> set[str]:
    seen, todo = set(), [pkg]
    while todo:
        for dep in _project_deps(todo.pop()) - seen:
            seen.add(dep)
            todo.append(dep)
    return seen


def test_package_dependencies_have_no_cycle():
    # colcon orders the build by these; a package that (transitively) depends on itself cannot be ordered.
    for pkg in PACKAGES:
        assert pkg not in _project_deps_closure(pkg), f"{pkg} depends on itself through its exec_depends"


@pytest.mark.parametrize("pkg", PACKAGES)
def test_setup_files(pkg):
    pkg_dir = SRC / pkg
    marker = pkg_dir / "resource" / pkg
    assert marker.is_file(), f"missing ament index marker {marker}"
    assert (pkg_dir / pkg / "__init__.py").is_file()

    kwargs = _setup_kwargs(pkg)
    assert ast.literal_eval(kwargs["version"]) == _manifest(pkg).findtext("version")
    entry_points = ast.literal_eval(kwargs["entry_points"]) if "entry_points" in kwargs else {}
    assert sorted(entry_points.get("console_scripts", [])) == sorted(ENTRY_POINTS[pkg])

    cfg = (pkg_dir / "setup.cfg").read_text()
    assert f"script_dir=$base/lib/{pkg}" in cfg and f"install_scripts=$base/lib/{pkg}" in cfg


def test_bringup_data_files_do_not_collide():
    # setup.py installs config/* and scenarios/*.yaml into the same share/quad_bringup/config.
    bringup = SRC / "quad_bringup"
    config = {p.name for p in bringup.glob("config/*") if p.is_file()}
    scenarios = {p.name for p in bringup.glob("scenarios/*.yaml")}
    assert not config & scenarios, f"same file name in config/ and scenarios/: {sorted(config & scenarios)}"


def _colcon() -> str | None:
    beside = Path(sys.executable).with_name("colcon")  # the venv's, even if the venv isn't activated
    return str(beside) if beside.is_file() else shutil.which("colcon")


def test_colcon_build(tmp_path):
    colcon = _colcon()
    if colcon is None:
        pytest.skip("colcon is not installed (it comes with requirements-dev.txt)")
    env = dict(os.environ, COLCON_HOME=str(tmp_path / "colcon_home"))  # ignore any user defaults/mixins
    cmd = [
        colcon, "--log-base", str(tmp_path / "log"),  # a global option: it goes before the verb
        "build",
        "--base-paths", "ros2_ws/src",
        "--build-base", str(tmp_path / "build"),
        "--install-base", str(tmp_path / "install"),
        "--event-handlers", "console_cohesion+", "desktop_notification-", "status-", "terminal_title-",
    ]
    proc = subprocess.run(
        cmd, cwd=REPO, env=env, stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=300
    )
    output = proc.stdout + proc.stderr
    assert proc.returncode == 0, f"colcon build failed:\n{output[-6000:]}"

    install = tmp_path / "install"
    for pkg in PACKAGES:
        assert (install / pkg / "share" / pkg / "package.xml").is_file(), pkg
        assert (install / pkg / "share" / "ament_index" / "resource_index" / "packages" / pkg).is_file(), pkg
    for pkg, script in (("quad_cli", "quad"), ("quad_recording", "recorder_node")):
        assert (install / pkg / "lib" / pkg / script).is_file(), script
    bringup_config = install / "quad_bringup" / "share" / "quad_bringup" / "config"
    shipped = [p for p in (SRC / "quad_bringup").glob("config/*") if p.is_file()]
    shipped += (SRC / "quad_bringup").glob("scenarios/*.yaml")
    assert {p.name for p in shipped} <= {p.name for p in bringup_config.iterdir()}
    for data in ("distributions", "tuned"):
        installed = {p.name for p in (install / "quad_bringup" / "share" / "quad_bringup" / data).iterdir()}
        assert {p.name for p in (SRC / "quad_bringup" / data).iterdir() if p.is_file()} <= installed, data


def test_data_dirs_come_from_the_share_dir_where_the_source_tree_is_not(monkeypatch, tmp_path):
    """One lookup (quad_bringup.data_files) for the parameter files, scenarios, tuned files and the DDS
    profile: the source tree, then the prefix's share dir (a wheel's data_files), then the ament index."""
    from quad_bringup import data_files, dds

    assert data_files.package_data_dir("tuned") == SRC / "quad_bringup" / "tuned"
    assert dds.fastdds_profile_path() == SRC / "quad_bringup" / "config" / dds.PROFILE_NAME
    # An installed (not editable) quad_bringup has no config/ beside the package.
    monkeypatch.setattr(data_files, "PACKAGE_DIR", tmp_path / "site-packages" / "quad_bringup")
    monkeypatch.setattr(data_files.sys, "prefix", str(tmp_path / "prefix"))
    colcon = tmp_path / "install" / "share" / "quad_bringup"
    (colcon / "config").mkdir(parents=True)
    (colcon / "config" / dds.PROFILE_NAME).write_text("<dds/>")
    (tmp_path / "install" / "share" / "ament_index" / "resource_index" / "packages").mkdir(parents=True)
    (tmp_path / "install" / "share" / "ament_index" / "resource_index" / "packages" / "quad_bringup").touch()
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path / "install"))
    assert data_files.package_data_dir("config") == colcon / "config"
    assert data_files.package_data_dir("scenarios") == colcon / "config"  # installed beside the parameters
    assert data_files.package_data_dir("tuned") == tmp_path / "site-packages" / "tuned"  # nowhere: the source path
    assert dds.fastdds_profile_path() == colcon / "config" / dds.PROFILE_NAME
    # A wheel's data_files under the running Python's prefix come before the ament index.
    wheel = tmp_path / "prefix" / "share" / "quad_bringup"
    (wheel / "config").mkdir(parents=True)
    (wheel / "config" / dds.PROFILE_NAME).write_text("<dds/>")
    assert data_files.package_data_dir("config") == wheel / "config"
    assert dds.fastdds_profile_path() == wheel / "config" / dds.PROFILE_NAME
    # Nowhere at all: the source path (so the error names it), and the profile's error names every place.
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path / "nowhere"))
    monkeypatch.setattr(data_files.sys, "prefix", str(tmp_path / "empty"))
    assert data_files.package_data_dir("config") == tmp_path / "site-packages" / "config"
    with pytest.raises(FileNotFoundError, match="looked in: .*site-packages/config.*empty/share"):
        dds.fastdds_profile_path()


@pytest.mark.parametrize("pkg", PACKAGES)
def test_share_dirs_are_indexed(pkg):
    # `make venv` links each package's share files into the venv (editable installs skip data_files),
    # and the Makefile/scripts/quad point AMENT_PREFIX_PATH there.
    if not os.environ.get("AMENT_PREFIX_PATH"):
        pytest.skip("AMENT_PREFIX_PATH is not set (run through make test / scripts/quad)")
    from ament_index_python.packages import get_package_share_directory

    share = Path(get_package_share_directory(pkg))
    assert (share / "package.xml").is_file()
    if pkg == "quad_bringup":
        shipped = [p for p in (SRC / pkg).glob("config/*") if p.is_file()] + list((SRC / pkg).glob("scenarios/*.yaml"))
        assert {p.name for p in shipped} <= {p.name for p in (share / "config").iterdir()}
