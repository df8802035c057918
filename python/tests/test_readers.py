"""The readers: KITTI, MCAP and cloud folders give the same scans; bad paths raise."""

import shutil

import numpy as np
import pytest

import lidarpose


def test_the_mcap_recording_holds_the_kitti_scans(lunar_seq):
    mcaps = list(lunar_seq.glob("*.mcap"))
    assert len(mcaps) == 1
    kitti = list(lidarpose.read_kitti(lunar_seq))
    recorded = list(lidarpose.read_mcap(str(mcaps[0])))
    assert len(recorded) == len(kitti)
    for (a, ta), (b, tb) in zip(kitti[:5], recorded[:5]):
        assert ta == tb and np.array_equal(a, b)


def test_a_folder_of_bin_files_reads_in_name_order(lunar_seq, tmp_path):
    folder = tmp_path / "clouds"
    folder.mkdir()
    bins = sorted((lunar_seq / "velodyne").glob("*.bin"))[:4]
    for b in bins:
        shutil.copy(b, folder / b.name)
    scans = list(lidarpose.read_clouds(str(folder), period_ns=50_000_000))
    assert [t for _, t in scans] == [0, 50_000_000, 100_000_000, 150_000_000]
    kitti = list(lidarpose.read_kitti(lunar_seq))[:4]
    assert all(np.array_equal(a, b) for (a, _), (b, _) in zip(scans, kitti))


def test_missing_or_corrupt_inputs_raise_io_errors(lunar_seq, tmp_path):
    with pytest.raises(lidarpose.IoError):
        lidarpose.read_kitti(str(tmp_path / "nowhere"))
    with pytest.raises(lidarpose.IoError):
        lidarpose.read_mcap(str(tmp_path / "none.mcap"))
    with pytest.raises(lidarpose.IoError):
        lidarpose.read_clouds(str(tmp_path))
    # A truncated scan: its read raises, the scans before it were delivered.
    seq = tmp_path / "cut"
    shutil.copytree(lunar_seq, seq)
    victim = sorted((seq / "velodyne").glob("*.bin"))[2]
    victim.write_bytes(victim.read_bytes()[:10])
    it = lidarpose.read_kitti(str(seq))
    next(it), next(it)
    with pytest.raises(lidarpose.IoError):
        next(it)


def test_metrics_refuse_a_trajectory_that_does_not_associate(tmp_path):
    a = tmp_path / "a.txt"
    a.write_text("0.0 0 0 0 0 0 0 1\n")
    with pytest.raises(ValueError):
        lidarpose.metrics(str(a), str(a))
    with pytest.raises(lidarpose.IoError):
        lidarpose.metrics(str(tmp_path / "none.txt"), str(a))
