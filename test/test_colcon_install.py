"""`colcon build` installs what `ros2 run` needs, and an installed node starts and stops."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGE = "spherical_vpc_ros"
EXECUTABLES = ("vpc_avoider", "svpc_sim", "svpc_replay", "svpc_play", "svpc_reindex")


@pytest.fixture(scope="module")
def install_base(tmp_path_factory) -> Path:
    colcon = Path(sys.executable).with_name("colcon")
    if not colcon.exists():
        colcon = Path(shutil.which("colcon") or "colcon")
    work = tmp_path_factory.mktemp("colcon")
    source = work / "src" / PACKAGE
    # Build from a clean copy of the package so nothing is written into the checkout.
    shutil.copytree(
        REPO,
        source,
        ignore=shutil.ignore_patterns(
            ".git",
            ".venv",
            "build",
            "install",
            "log",
            "runs",
            "*.egg-info",
            "__pycache__",
            ".pytest_cache",
            ".ruff_cache",
            ".hypothesis",
        ),
    )
    result = subprocess.run(
        [
            str(colcon),
            "--log-base",
            str(work / "log"),
            "build",
            "--base-paths",
            str(work / "src"),
            "--build-base",
            str(work / "build"),
            "--install-base",
            str(work / "install"),
        ],
        cwd=work,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    return work / "install"


def _env(install_base: Path) -> dict[str, str]:
    """What `source install/setup.bash` sets up for this package."""
    prefix = install_base / PACKAGE
    site = next((prefix / "lib").glob("python3*/site-packages"))
    env = dict(os.environ)
    env["AMENT_PREFIX_PATH"] = f"{prefix}{os.pathsep}{env.get('AMENT_PREFIX_PATH', '')}"
    env["PYTHONPATH"] = f"{site}{os.pathsep}{env.get('PYTHONPATH', '')}"
    env["ROS_DOMAIN_ID"] = str(100 + os.getpid() % 100)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    return env


def test_install_layout(install_base):
    prefix = install_base / PACKAGE
    for name in EXECUTABLES:
        exe = prefix / "lib" / PACKAGE / name
        assert exe.is_file() and os.access(exe, os.X_OK), exe
    share = prefix / "share" / PACKAGE
    assert (share / "package.xml").is_file()
    configs = sorted(p.name for p in (share / "config").glob("*.yaml"))
    assert "vpc_avoider.yaml" in configs
    assert len(list((share / "config" / "scenarios").glob("*.yaml"))) >= 21
    assert (prefix / "share" / "ament_index" / "resource_index" / "packages" / PACKAGE).is_file()


def test_ament_index_resolves_the_package(install_base):
    code = (
        "from ament_index_python.packages import get_package_prefix, "
        "get_package_share_directory as share;"
        f"print(get_package_prefix('{PACKAGE}')); print(share('{PACKAGE}'))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        env=_env(install_base),
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    assert Path(out[0]) == install_base / PACKAGE
    assert Path(out[1]) == install_base / PACKAGE / "share" / PACKAGE


def test_installed_bag_tools_run_and_find_the_share_config(install_base):
    """The replay's default node parameters come from the installed share directory."""
    env = _env(install_base)
    prefix = install_base / PACKAGE
    for tool in ("svpc_replay", "svpc_play", "svpc_reindex"):
        result = subprocess.run(
            [str(prefix / "lib" / PACKAGE / tool), "--help"],
            env=env,
            capture_output=True,
            text=True,
            cwd=install_base,
            timeout=60,
        )
        assert result.returncode == 0 and "usage" in result.stdout.lower(), result.stderr
    code = "from spherical_vpc_ros.sim.report import default_scenario_dir as d; print(d())"
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True,
        cwd=install_base,
    ).stdout.strip()  # fmt: skip
    assert Path(out) == prefix / "share" / PACKAGE / "config" / "scenarios"


def test_installed_node_starts_with_params_file_and_stops_on_sigint(install_base):
    env = _env(install_base)
    prefix = install_base / PACKAGE
    params = prefix / "share" / PACKAGE / "config" / "vpc_avoider.yaml"
    # Exactly what `ros2 run spherical_vpc_ros vpc_avoider --ros-args --params-file …` runs.
    process = subprocess.Popen(
        [
            str(prefix / "lib" / PACKAGE / "vpc_avoider"),
            "--ros-args",
            "--params-file",
            str(params),
        ],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        cwd=install_base,
    )
    lines: list[str] = []
    try:
        deadline = time.monotonic() + 120
        assert process.stdout is not None
        os.set_blocking(process.stdout.fileno(), False)
        while time.monotonic() < deadline and not any("VPC ready" in line for line in lines):
            chunk = process.stdout.readline()
            if chunk:
                lines.append(chunk)
            elif process.poll() is not None:
                break
            else:
                time.sleep(0.05)
        assert any("VPC ready" in line for line in lines), "".join(lines)
        time.sleep(1.0)  # let it run a few control steps
        assert process.poll() is None, "".join(lines)
        process.send_signal(signal.SIGINT)
        code = process.wait(timeout=20)
    finally:
        if process.poll() is None:
            process.kill()
    rest = process.stdout.read() if process.stdout else ""
    assert code == 0, "".join(lines) + rest
    assert "Traceback" not in "".join(lines) + rest
