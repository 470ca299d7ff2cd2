"""docker/ cannot be built here (no Docker engine): check that every path, package, executable,
parameter file and node option that the Dockerfile, compose file and entrypoint name exists."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parents[2]
DOCKER = REPO / "docker"


def dockerfile():
    return (DOCKER / "Dockerfile").read_text()


def copies() -> dict[str, Path]:
    """Container path -> repository path, from the COPY lines (WORKDIR /ws)."""
    out = {}
    for line in dockerfile().splitlines():
        m = re.match(r"COPY\s+(\S+)\s+(\S+)$", line.strip())
        if m:
            src, dst = m.groups()
            dst = dst if dst.startswith("/") else "/ws/" + dst
            out[dst.rstrip("/")] = REPO / src
    return out


def to_repo(container_path: str) -> Path:
    for dst, src in sorted(copies().items(), key=lambda kv: -len(kv[0])):
        if container_path == dst or container_path.startswith(dst + "/"):
            return src / container_path[len(dst):].lstrip("/")
    raise AssertionError(f"{container_path} is not copied into the image")


def console_scripts(pkg: str) -> set[str]:
    text = (REPO / "src" / pkg / "setup.py").read_text()
    return set(re.findall(r'"([\w-]+) = [\w.]+:main"', text))


def node_options(pkg: str, exe: str) -> set[str]:
    """The options the executable's module declares (its OPTIONS table)."""
    import importlib

    return {o.name for o in importlib.import_module(f"{pkg}.{exe}").OPTIONS}


def test_base_image_and_copied_paths_exist():
    assert re.search(r"^FROM ros:jazzy-ros-base\b", dockerfile(), re.M)
    for dst, src in copies().items():
        assert src.exists(), f"COPY source for {dst} missing: {src}"


def test_default_command_names_files_that_exist():
    cmd = re.search(r"^CMD (\[.*\])$", dockerfile(), re.M).group(1)
    for arg in yaml.safe_load(cmd):
        for path in re.findall(r"(/ws/\S+\.(?:py|yaml))", arg):
            assert to_repo(path).is_file(), path


def test_compose_services_run_real_nodes_with_real_parameters():
    doc = yaml.safe_load((DOCKER / "compose.yaml").read_text())
    assert {"sim", "controller", "monitor"} <= set(doc["services"])
    assert "bags" in doc["volumes"]
    for name, svc in doc["services"].items():
        build = svc["build"]
        assert (DOCKER / build["context"] / build["dockerfile"]).resolve() == (DOCKER / "Dockerfile").resolve()
        cmd = svc["command"]
        assert cmd[:2] == ["ros2", "run"], name
        pkg, exe = cmd[2], cmd[3]
        assert (REPO / "src" / pkg / "package.xml").is_file(), pkg
        assert exe in console_scripts(pkg), f"{pkg} has no executable {exe}"
        args = cmd[4:]
        assert args[0] == "--ros-args"
        for i, a in enumerate(args):
            if a == "--params-file":
                assert to_repo(args[i + 1]).is_file(), args[i + 1]
            if a == "-p":
                key = args[i + 1].split(":=")[0]
                assert key in node_options(pkg, exe), f"{exe} has no option {key}"
        assert any(v.endswith(":/ws/runs") for v in svc["volumes"])


def test_entrypoint_sources_ros_and_the_workspace():
    text = (DOCKER / "entrypoint.sh").read_text()
    assert "source /opt/ros/jazzy/setup.bash" in text and "source /ws/install/setup.bash" in text
    assert shlex.split(re.search(r"^ENTRYPOINT (.*)$", dockerfile(), re.M).group(1).strip("[]").replace(",", " "))
    assert (DOCKER / "entrypoint.sh").stat().st_mode & 0o111, "entrypoint.sh must be executable"
