"""The engine from Python: the same poses as the Rust loop, bit for bit; refused scans
raise and leave the engine usable; input conversion; the estimate's fields."""

from pathlib import Path

import numpy as np
import pytest

import lidarpose


def python_replay(seq, sensor="flash"):
    eng = lidarpose.Engine(sensor=sensor)
    return np.stack([eng.step(scan, t).pose for scan, t in lidarpose.read_kitti(seq)])


def test_python_and_rust_replays_give_bit_identical_poses(lunar_seq, tmp_path):
    py = python_replay(lunar_seq)
    rust = lidarpose.replay_in_rust(str(lunar_seq), sensor="flash")
    assert py.shape == rust.shape and py.shape[0] > 50
    assert np.array_equal(py, rust)
    # And so the same T_error, through the same metric code.
    stamps = [t for _, t in lidarpose.read_kitti(lunar_seq)]
    scored = []
    for name, poses in (("python", py), ("rust", rust)):
        est = tmp_path / f"{name}_tum.txt"
        lidarpose.write_tum(str(est), stamps, poses)
        scored.append(lidarpose.metrics(str(est), str(lunar_seq / "poses_tum.txt")))
    assert scored[0] == scored[1]



def scored_replay(eng, seq, est):
    """`eng` over the KITTI folder `seq`, its poses written to the TUM file `est` and scored
    against the folder's truth; returns the metrics, the stamps and the poses."""
    stamps, poses = [], []
    for scan, t in lidarpose.read_kitti(seq):
        poses.append(eng.step(scan, t).pose)
        stamps.append(t)
    lidarpose.write_tum(str(est), stamps, poses)
    return lidarpose.metrics(str(est), str(seq / "poses_tum.txt")), stamps, poses


# 1.5 × the refined lunar system's 0.087 % on the conftest sequence (the rse model: 0.087 %).
LUNAR_REFINED_BOUND_PCT = 0.13


def test_the_python_replay_is_scored_by_the_verification_metrics(lunar_seq, tmp_path):
    est = tmp_path / "est_tum.txt"
    m, stamps, poses = scored_replay(lidarpose.Engine(sensor="flash"), lunar_seq, est)
    # Measured on this sequence (lunar-descent, terrain 5, seed 5; `lidarpose simulate
    # --terrain-seed 5 --seed 5`, then `lidarpose replay --refine default|off`): 0.087 % with
    # the refinement, 0.188 % without. The bound is the refined figure × 1.5, so the network
    # alone fails it.
    assert 0.0 < m["t_error_pct"] < LUNAR_REFINED_BOUND_PCT, m
    assert {"e_t_m", "e_t_se3_m", "rpe_1frame_m", "rpy_mae_deg", "segments"} <= m.keys()
    with pytest.raises(ValueError):
        lidarpose.write_tum(str(est), stamps[:-1], poses)


def test_a_refused_scan_raises_and_leaves_the_engine_usable(lunar_seq):
    scans = list(lidarpose.read_kitti(lunar_seq))[:6]
    clean = lidarpose.Engine(sensor="flash")
    want = [clean.step(s, t).pose for s, t in scans]
    eng = lidarpose.Engine(sensor="flash")
    got = []
    for k, (s, t) in enumerate(scans):
        if k == 3:
            with pytest.raises(lidarpose.StepError) as refused:
                eng.step(np.full((100, 3), np.nan, np.float32), t - 1)
            assert refused.value.status_name == "NoValidPoints"
            assert refused.value.status == 4
            with pytest.raises(lidarpose.StepError) as empty:
                eng.step(np.zeros((0, 3), np.float32), t - 1)
            assert empty.value.status_name == "EmptyScan"
            assert isinstance(empty.value, lidarpose.Error)
        got.append(eng.step(s, t).pose)
    assert all(np.array_equal(a, b) for a, b in zip(got, want))


def test_any_array_of_points_is_taken_once_converted(lunar_seq):
    scans = list(lidarpose.read_kitti(lunar_seq))[:3]
    as_f32, as_f64, as_strided = (lidarpose.Engine(sensor="flash") for _ in range(3))
    for s, t in scans:
        assert s.dtype == np.float32 and s.flags["C_CONTIGUOUS"]
        a = as_f32.step(s, t).pose
        b = as_f64.step(s.astype(np.float64), t).pose
        # A Fortran-ordered copy: not C-contiguous, converted once.
        c = as_strided.step(np.asfortranarray(s), t).pose
        assert np.array_equal(a, b) and np.array_equal(a, c)
    with pytest.raises(ValueError):
        as_f32.step(np.zeros((10, 2), np.float32), 10**12)
    with pytest.raises(ValueError):
        as_f32.step("not points", 10**12)


def test_the_estimate_has_the_documented_fields(lunar_seq):
    eng = lidarpose.Engine(sensor="flash")
    it = iter(lidarpose.read_kitti(lunar_seq))
    first = eng.step(*next(it))
    assert first.health["reset"] and first.health["flags"] & 1
    second = eng.step(*next(it))
    r = second.rotation
    assert r.shape == (3, 3) and r.dtype == np.float32
    assert np.allclose(r @ r.T, np.eye(3), atol=1e-5)
    assert second.translation.shape == (3,) and second.pose.shape == (4, 4)
    h = second.health
    assert h["refined"] and not h["untrusted"] and not h["arena_off"]
    assert 0.0 < h["inlier_fraction"] <= 1.0 and h["residual_m"] > 0.0
    assert len(h["axis_sigma"]) == 6 and set(h["weak_axes"]) <= {"rx", "ry", "rz", "tx", "ty", "tz"}


def test_a_rotation_prior_is_taken_and_a_non_rotation_refused(lunar_seq):
    eng = lidarpose.Engine(sensor="flash")
    it = iter(lidarpose.read_kitti(lunar_seq))
    eng.step(*next(it))
    scan, t = next(it)
    with pytest.raises(ValueError):
        eng.step(scan, t, prior=2.0 * np.eye(3))
    est = eng.step(scan, t, prior=np.eye(3))
    assert est.pose.shape == (4, 4)


def test_a_bad_model_or_setting_is_refused_at_init(tmp_path):
    with pytest.raises(lidarpose.InitError) as missing:
        lidarpose.Engine(sensor="flash", model=str(tmp_path / "none.onnx"))
    assert missing.value.status_name == "ModelUnreadable"
    junk = tmp_path / "junk.onnx"
    junk.write_bytes(b"not a model")
    with pytest.raises(lidarpose.InitError):
        lidarpose.Engine(sensor="flash", model=str(junk))
    with pytest.raises(ValueError):
        lidarpose.Engine(sensor="sonar")
    with pytest.raises(ValueError):
        lidarpose.Engine(sensor="flash", refine="sometimes")
    assert lidarpose.Engine(sensor="vlp16", refine="off").sensor == "vlp16-drone"


RSE_MODEL = Path(__file__).resolve().parents[2] / "models" / "flight_rse.onnx"


def test_the_rse_model_loads_through_the_same_call_and_a_spinning_profile_refuses_it(lunar_seq, tmp_path):
    # models/flight_rse.onnx declares the range, slope and elevation modality (issue #21): the
    # engine makes those images from the same scans, with no other argument.
    eng = lidarpose.Engine(sensor="flash", model=str(RSE_MODEL))
    m, _, _ = scored_replay(eng, lunar_seq, tmp_path / "rse_tum.txt")
    # Measured 0.087 % (`lidarpose replay --model models/flight_rse.onnx`); bound × 1.5.
    assert 0.0 < m["t_error_pct"] < LUNAR_REFINED_BOUND_PCT, m
    with pytest.raises(lidarpose.InitError) as refused:
        lidarpose.Engine(sensor="vlp16", model=str(RSE_MODEL))
    assert refused.value.status_name == "ModalityMismatch"
    assert "rse" in str(refused.value) and "vlp16-drone" in str(refused.value)


def test_every_refinement_back_end_and_the_deskew_are_selectable(drone_seq):
    # The local map (`map`, `both`) and the deskew of the sweep are no profile's default
    # (models/MODEL_CARD.md, "Limits"); Python selects them as the C configuration does.
    scans = list(lidarpose.read_kitti(drone_seq))[:12]

    def run(**choice):
        eng = lidarpose.Engine(sensor="vlp16", **choice)
        return [eng.step(s, t) for s, t in scans]

    pair = run()
    assert all(
        np.array_equal(a.pose, b.pose) for a, b in zip(pair, run(back_end="pair", deskew=False))
    )
    for choice in ({"back_end": "map"}, {"back_end": "both"}, {"deskew": True}):
        got = run(**choice)
        refined = sum(e.health["refined"] for e in got[1:])
        assert refined == len(got) - 1, (choice, refined)
        assert not all(np.array_equal(a.pose, b.pose) for a, b in zip(got, pair)), choice
    with pytest.raises(ValueError, match="back_end"):
        lidarpose.Engine(sensor="vlp16", back_end="octree")
    # The flash LiDAR has no sweep to deskew.
    with pytest.raises(ValueError, match="deskew"):
        lidarpose.Engine(sensor="flash", deskew=True)
