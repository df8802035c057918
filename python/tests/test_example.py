"""The README's example: replays a KITTI folder, prints the metrics, writes the plot."""

import pathlib
import shutil
import subprocess
import sys

import pytest

pytest.importorskip("matplotlib")

EXAMPLE = pathlib.Path(__file__).parent.parent / "examples" / "replay_kitti.py"


def test_the_example_replays_scores_and_plots(lunar_seq, tmp_path):
    seq = tmp_path / "seq"
    shutil.copytree(lunar_seq, seq)
    done = subprocess.run(
        [sys.executable, str(EXAMPLE), str(seq)], capture_output=True, text=True, check=True
    )
    assert "T_error" in done.stdout, done.stdout
    assert (seq / "trajectory.png").stat().st_size > 10_000
    assert (seq / "estimate_tum.txt").read_text().count("\n") > 50
