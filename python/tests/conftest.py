"""Shared fixtures: the ``spacetime`` command line to compare against, and
the real clips and robot of the shared data.

The command line is ``$SPACETIME_CLI``, else ``target/release/spacetime``
of this checkout (``cargo test --workspace --release`` and ``cargo build
--release -p spacetime-cli`` build it). The clips are in
``$SPACETIME_MOCAP_DIR``, else ``../shared/data/mocap`` beside the project
root; the robot in ``$SPACETIME_ROBOTS_DIR``, else
``../shared/data/robots``. What is missing skips the tests that need it,
saying so (``pytest -rs`` lists why), and under ``CI=true`` fails them.
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
CI = os.environ.get("CI") == "true"


def missing(message: str) -> None:
    """Skips the calling test, or fails it under ``CI=true``."""
    if CI:
        pytest.fail(f"{message}: under CI=true the tests that need it must run")
    pytest.skip(message)


class Cli:
    """Runs the ``spacetime`` binary."""

    def __init__(self, path: Path):
        self.path = path

    def run(self, *args: object, ok: bool = True) -> subprocess.CompletedProcess:
        """Runs ``spacetime ARGS``; with ``ok`` the run must succeed."""
        p = subprocess.run(
            [str(self.path), *map(str, args)],
            capture_output=True,
            text=True,
            stdin=subprocess.DEVNULL,
        )
        if ok and p.returncode != 0:
            raise AssertionError(
                f"spacetime {' '.join(map(str, args))} exited {p.returncode}:\n{p.stderr}"
            )
        return p

    def error(self, *args: object) -> str:
        """The message of a run that fails: its ``error: …`` line, without
        the prefix (and without clap's ``For more information`` hint)."""
        p = self.run(*args, ok=False)
        assert p.returncode != 0, f"spacetime {args} succeeded"
        lines = [l for l in p.stderr.splitlines() if l.startswith("error: ")]
        assert lines, p.stderr
        return lines[-1][len("error: ") :]


@pytest.fixture(scope="session")
def cli() -> Cli:
    """The command line the package must agree with."""
    given = os.environ.get("SPACETIME_CLI")
    path = Path(given) if given else ROOT / "target" / "release" / "spacetime"
    if not path.is_file():
        missing(
            f"the spacetime binary was not found at {path} "
            "(cargo build --release -p spacetime-cli, or set SPACETIME_CLI)"
        )
    return Cli(path)


def mocap_dir() -> Path:
    given = os.environ.get("SPACETIME_MOCAP_DIR")
    return Path(given) if given else ROOT.parent / "shared" / "data" / "mocap"


@pytest.fixture(scope="session")
def mocap():
    """A function giving the path of a shared clip by file name (the test
    is skipped, or fails under CI, without the data)."""

    def clip(name: str) -> Path:
        path = mocap_dir() / name
        if not path.is_file():
            missing(
                f"real mocap clip not found at {path}; set SPACETIME_MOCAP_DIR"
            )
        return path

    return clip


@pytest.fixture(scope="session")
def g1() -> Path:
    """The Unitree G1 URDF of the shared data."""
    given = os.environ.get("SPACETIME_ROBOTS_DIR")
    base = Path(given) if given else ROOT.parent / "shared" / "data" / "robots"
    path = base / "unitree_g1" / "g1_29dof_rev_1_0.urdf"
    if not path.is_file():
        missing(f"robot model not found at {path}; set SPACETIME_ROBOTS_DIR")
    return path


@pytest.fixture(scope="session")
def walk(cli: Cli, tmp_path_factory) -> Path:
    """The built-in example walk as the command line writes it."""
    path = tmp_path_factory.mktemp("walk") / "walk.bvh"
    cli.run("example", "-o", path)
    return path


def pytest_report_header(config):
    """Which package is under test, and against what."""
    import spacetime

    given = os.environ.get("SPACETIME_CLI")
    cli = Path(given) if given else ROOT / "target" / "release" / "spacetime"
    return [
        f"spacetime {spacetime.__version__} from {Path(spacetime.__file__).parent}",
        f"command line: {cli}{'' if cli.is_file() else ' (missing)'}",
        f"mocap clips: {mocap_dir()}{'' if mocap_dir().is_dir() else ' (missing)'}",
    ]
