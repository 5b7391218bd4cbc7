"""Shared fixtures: where the repository's test data, the shared real data and the CLI are."""

import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "tests" / "data"


def shared_data():
    """The shared third-party data beside the repository (or its worktrees), if present."""
    for rel in ("../shared/data", "../../shared/data"):
        d = (ROOT / rel).resolve()
        if d.is_dir():
            return d
    return None


def cli_path():
    """The gtubes binary: $GTUBES_CLI, else the workspace's debug or release build."""
    env = os.environ.get("GTUBES_CLI")
    if env:
        return env
    for prof in ("debug", "release"):
        p = ROOT / "target" / prof / "gtubes"
        if p.is_file():
            return str(p)
    return shutil.which("gtubes")


@pytest.fixture(scope="session")
def cli():
    path = cli_path()
    if path is None:
        pytest.skip("the gtubes binary is not built (cargo build, or set GTUBES_CLI)")

    def run(*args, check=True):
        r = subprocess.run([path, *map(str, args)], capture_output=True, text=True)
        if check and r.returncode != 0:
            raise AssertionError(f"gtubes {' '.join(map(str, args))} failed:\n{r.stderr}")
        return r

    run.path = path
    return run


@pytest.fixture(scope="session")
def cli_info(cli):
    def info(path, *flags):
        # --bvh: Scene.info() reports the built scene's BVH, which `info` builds on request.
        return json.loads(cli("info", path, "--json", "--bvh", *flags).stdout)

    return info


@pytest.fixture
def data():
    return DATA


@pytest.fixture
def shared():
    d = shared_data()
    if d is None:
        pytest.skip("../shared/data is not present (real third-party files)")
    return d
