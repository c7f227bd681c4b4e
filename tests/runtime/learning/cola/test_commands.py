"""`numerla train` and `numerla collect`: reproducible from a seed, files written, bad input refused."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from typer.testing import CliRunner

from runtime.applications.cli import app
from runtime.learning.cola.offline_data import OfflineData
from runtime.learning.cola.policy import NumpyPolicy, load_policy, policy_fingerprint

runner = CliRunner()


def test_train_is_reproducible_and_collect_uses_the_new_policy(tmp_path: Path) -> None:
    fingerprints = []
    for i in range(2):
        out, png = tmp_path / f"p{i}.pt", tmp_path / f"c{i}.png"
        res = runner.invoke(app, ["train", "--seed", "5", "--steps", "3000", "--eval-every", "0", "--out", str(out), "--curve", str(png)])
        assert res.exit_code == 0, res.output
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 1000
        assert png.with_suffix(".csv").read_text().startswith("steps,mean_return")
        fingerprints.append(policy_fingerprint(NumpyPolicy.load(out)))
        assert load_policy(out).meta["seed"] == 5
    assert fingerprints[0] == fingerprints[1]

    data_path = tmp_path / "dz.npz"
    res = runner.invoke(app, ["collect", "--episodes", "1", "--policy", str(tmp_path / "p0.pt"), "--out", str(data_path)])
    assert res.exit_code == 0, res.output
    data = OfflineData.load(data_path)
    assert data.meta["policy"] == fingerprints[0]
    assert len(np.unique(data.episode)) == 6  # 2 modes x 3 gaps x 1 episode


def test_bad_arguments_exit_2_without_traceback(tmp_path: Path) -> None:
    for args in (["train", "--steps", "0"], ["collect", "--episodes", "0"], ["collect", "--policy", str(tmp_path / "none.pt")]):
        res = runner.invoke(app, args)
        assert res.exit_code == 2, (args, res.output)
        assert "Traceback" not in res.output



