"""The robustness figures show the shipped policies: every sweep's JSON records the files its
policies were read from, and they are the files shipped today (``experiments/robustness_sweeps.py``)."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest

REPOSITORY = Path(__file__).resolve().parents[2]
SWEEPS = sorted((REPOSITORY / "docs/results/training/robustness").glob("*/*.json"))


def test_there_are_sweeps_for_the_three_one_joint_tasks_and_the_field_chain() -> None:
    assert {path.parent.name for path in SWEEPS} == {"TwoBeam-v0", "TwoBeamSensors-v0", "TwoBeamField-v0",
                                                     "BeamChainField-v0"}


@pytest.mark.parametrize("path", SWEEPS, ids=lambda p: f"{p.parent.name}/{p.stem}")
def test_a_sweep_records_the_shipped_files_of_every_policy_it_plots(path: Path) -> None:
    sweep = json.loads(path.read_text())
    assert sweep["command"].startswith("python experiments/robustness_sweeps.py --task " + sweep["task"])
    policies = sweep["policies"]
    assert "paper" in policies and len(policies) >= 4
    chain = sweep["task"].startswith("jointgym/BeamChain")
    for name, entry in policies.items():
        if chain and name in ("k-law", "clipped-lqg"):  # from no file: tuned when it runs, or its defaults
            assert not entry["files"] and (name != "k-law" or entry["spec"].startswith("k-law:K2="))
        elif name != "paper":
            assert entry["files"], f"{name}: no files recorded"
        for relative, digest in entry["files"].items():
            file = REPOSITORY / relative
            assert relative.startswith("jointgym/policies/"), f"{name}: {relative} is not a shipped policy"
            assert file.is_file(), f"{name}: {relative} is no longer shipped"
            assert hashlib.sha256(file.read_bytes()).hexdigest() == digest, (
                f"{name}: {relative} changed since {path.name} was made; rerun {sweep['command']}")
        assert "/work/" not in entry["spec"] and not entry["spec"].split(":", 1)[-1].startswith("/")
    assert all(set(row) == set(policies) for row in sweep["rows"])
    assert len(sweep["rows"]) == len(sweep["values"])
    assert path.with_suffix(".png").is_file() and path.with_suffix(".md").is_file()


def test_an_unknown_sweep_is_refused_before_any_run(tmp_path) -> None:
    """``--sweep`` names sweeps of ``SWEEPS``: another exits 2 with one line naming the allowed
    ones, and nothing is written."""
    import subprocess
    import sys

    out = tmp_path / "sweeps"
    result = subprocess.run([sys.executable, str(REPOSITORY / "experiments/robustness_sweeps.py"), "--task",
                             "jointgym/BeamChain-v0", "--sweep", "mu,bogus", "--out", str(out)],
                            capture_output=True, text=True)
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1
    assert "unknown sweep 'bogus'; allowed: mu, delay, noise, pulses" in result.stderr
    assert not out.exists()
