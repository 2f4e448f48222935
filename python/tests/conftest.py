"""Shared fixtures: the repository, the `contextflow` command, projects of one's own."""

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def repo() -> Path:
    return REPO


@pytest.fixture(scope="session")
def cli() -> str:
    """The command line, as `cargo build` leaves it (built here if missing)."""
    given = os.environ.get("CONTEXTFLOW_BIN")
    if given:
        return given
    path = REPO / "target" / "debug" / "contextflow"
    if not path.exists():
        subprocess.run(["cargo", "build", "--locked", "-p", "contextflow-cli"], cwd=REPO, check=True)
    return str(path)


@pytest.fixture
def project_copy(tmp_path: Path) -> Path:
    """The shipped grammar, contracts and rules, in a folder of the test's own."""
    for sub in ("grammar", "contracts", "rules"):
        shutil.copytree(REPO / sub, tmp_path / sub)
    return tmp_path


def fixture_sequence(name: str):
    """A runtime fixture: its workflow path and its (step, packet) pairs."""
    path = REPO / "tests" / "fixtures" / "runtime" / name
    seq = json.loads(path.read_text())
    workflow = (path.parent / seq["workflow"]).resolve()
    return workflow, [(p["step"], p["packet"]) for p in seq["packets"]]


def follow(cli: str, name: str):
    """`contextflow follow --json` on a fixture: (step, row, update) per decision."""
    out = subprocess.run(
        [cli, "follow", "--json", str(REPO / "tests" / "fixtures" / "runtime" / name)],
        cwd=REPO,
        check=True,
        capture_output=True,
        text=True,
        env={k: v for k, v in os.environ.items() if k != "CONTEXTFLOW_ROOT"},
    )
    return [(r["step"], r["fired"], r["update"]) for r in json.loads(out.stdout)]


FIXTURES = [
    "normal_progress.json",
    "stage_lock.json",
    "unsupported_handoff.json",
    "executor_context_mismatch.json",
    "over_scoped_repair.json",
]
