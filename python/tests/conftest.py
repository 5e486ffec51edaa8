"""Shared fixtures: the repository's files, and the `softilc` command line the model terms are
checked against (SOFTILC_BIN, else target/debug/softilc; missing is a failure, never a skip)."""

import os
import pathlib
import subprocess

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]
SCENARIOS = REPO / "scenarios"
ROBOTS = SCENARIOS / "robots"


@pytest.fixture(scope="session")
def softilc_bin():
    path = pathlib.Path(os.environ.get("SOFTILC_BIN", REPO / "target" / "debug" / "softilc"))
    if not path.is_file():
        pytest.fail(f"the softilc command line is not at {path}: run `cargo build -p softilc` or set SOFTILC_BIN")
    return path


def run_cli(softilc_bin, *args):
    done = subprocess.run([str(softilc_bin), *map(str, args)], capture_output=True, text=True, timeout=600)
    if done.returncode != 0:
        raise AssertionError(f"softilc {' '.join(map(str, args))} exited {done.returncode}: {done.stderr}")
    return done.stdout
