"""Shared fixtures: one simulated lunar sequence (KITTI folder, TUM truth, MCAP) and one short
drone sequence (KITTI folder, TUM truth) per session."""

import pytest

import lidarpose


def _simulated(tmp_path_factory, scenario, mcap, min_frames):
    out = tmp_path_factory.mktemp("sim") / scenario
    summary = lidarpose.simulate(
        scenario=scenario, terrain_seed=5, seed=5, out=str(out), mcap=mcap
    )
    assert summary["frames"] > min_frames
    return out


@pytest.fixture(scope="session")
def lunar_seq(tmp_path_factory):
    return _simulated(tmp_path_factory, "lunar-descent", mcap=True, min_frames=50)


@pytest.fixture(scope="session")
def drone_seq(tmp_path_factory):
    return _simulated(tmp_path_factory, "drone-mockup", mcap=False, min_frames=20)
