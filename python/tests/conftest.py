"""Shared fixtures: one simulated lunar sequence (KITTI folder, TUM truth, MCAP) per session."""

import pytest

import lidarpose


@pytest.fixture(scope="session")
def lunar_seq(tmp_path_factory):
    out = tmp_path_factory.mktemp("sim") / "lunar"
    summary = lidarpose.simulate(
        scenario="lunar-descent", terrain_seed=5, seed=5, out=str(out), mcap=True
    )
    assert summary["frames"] > 50
    return out


@pytest.fixture(scope="session")
def drone_seq(tmp_path_factory):
    out = tmp_path_factory.mktemp("sim") / "drone"
    summary = lidarpose.simulate(
        scenario="drone-mockup", terrain_seed=5, seed=5, out=str(out), mcap=False
    )
    assert summary["frames"] > 20
    return out
