"""Shared fixtures: the CLI binary the results are compared with, and small cases."""

import csv
import json
import os
import pathlib
import subprocess

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]
DEFAULT_TOML = REPO / "configs" / "default.toml"
PAPER_TOML = REPO / "configs" / "paper-nlpid.toml"
# A short tuning case: the default configuration's step, 1 s.
SHORT = ["sim.horizon=1.0"]


def history_without_timing(d):
    """A run directory's history.csv rows without their timing columns."""
    with open(os.path.join(d, "history.csv")) as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        del r["evals_per_s"], r["elapsed_s"]
    return rows


def _binary() -> pathlib.Path:
    env = os.environ.get("QUADTUNE_BIN")
    p = pathlib.Path(env) if env else REPO / "target" / "release" / "quadtune-gpu"
    if not p.is_file():
        raise RuntimeError(
            f"{p} not found: build it with `cargo build --release` or set QUADTUNE_BIN"
        )
    return p


@pytest.fixture(scope="session")
def cli():
    """Runs quadtune-gpu with arguments; returns stdout (raises on a non-zero exit)."""
    exe = _binary()
    env = dict(os.environ)
    env.setdefault("XDG_RUNTIME_DIR", "/tmp")

    def run(*args, check=True):
        r = subprocess.run(
            [str(exe), *map(str, args)], capture_output=True, text=True, env=env
        )
        if check and r.returncode != 0:
            raise AssertionError(f"quadtune-gpu {' '.join(map(str, args))}: {r.stderr}")
        return r

    return run


@pytest.fixture(scope="session")
def cli_json(cli):
    def run(*args):
        return json.loads(cli(*args).stdout)

    return run
