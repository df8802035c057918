"""The second classical reference for a scenario: KISS-ICP (`pip install kiss-icp`), its
default pipeline (a local voxel map, point-to-point ICP with the adaptive threshold, constant
velocity prediction) on the full-resolution scans of a dataset written with `--kitti`, scored
as gicp_baseline.py scores small_gicp (the same per-sequence rows and summary, T_error from
metrics.trajectory_errors). No training; issue #19 quotes it on the drone test split:

    lidarpose dataset --out ../../out/dsdrone240_kitti --trajectories 240 --scenario drone-mockup --kitti
    .venv/bin/python kiss_icp_baseline.py --data ../../out/dsdrone240_kitti --split test --out ../../out/kiss_icp_drone_test.json

Each sequence runs as `kiss_icp_pipeline <sequence>/velodyne` would: KISS-ICP's generic
reader of `.bin` files (x, y, z of each point, no per-point time), `load_config(None)` (its
defaults: max range 100 m, voxel max_range / 100 = 1 m, adaptive threshold from 2 m, deskew
on, which without per-point times leaves the scan as it is) and one `KissICP.register_frame`
per scan. KISS-ICP gives absolute poses W_T_L(k) (W = L(0)); the eq. 1 pair (R, T) from the
older scan's frame into the newer's is inverse(W_T_L(k+1)) · W_T_L(k), the inverse of
metrics.accumulate's step. `--check-truth` puts each sequence's `poses.txt` (the truth in the
same absolute form) through that conversion instead: its T_error must be about 0.

The length parameters are KISS-ICP's, tuned for cars; `--max-range`, `--voxel-size`,
`--initial-threshold` and `--min-motion-th` override them (a variant, to be labelled as one).
"""
import argparse
import json
import time
from pathlib import Path

import numpy as np
from kiss_icp.config import load_config
from kiss_icp.datasets.generic import GenericDataset
from kiss_icp.kiss_icp import KissICP

import metrics
from gicp_baseline import SPLITS, emit, entries, score, summary


def relative_from_absolute(poses):
    """Absolute poses W_T_L(k) [N + 1, 4, 4] -> the N eq. 3 pairs, inverse(W_T_L(k+1)) · W_T_L(k)."""
    return np.array([metrics.eq3(np.linalg.inv(poses[k + 1]) @ poses[k]) for k in range(len(poses) - 1)],
                    dtype=np.float32).reshape(-1, 12)


def kitti_poses(path: Path):
    """A KITTI poses file (3 x 4 row-major per line) -> [N, 4, 4]."""
    rows = np.loadtxt(path, dtype=np.float64).reshape(-1, 12)
    out = np.tile(np.eye(4), (len(rows), 1, 1))
    out[:, :3, :4] = rows.reshape(-1, 3, 4)
    return out


def config(a):
    c = load_config(None)
    if a.max_range is not None:
        c.data.max_range = a.max_range
        if a.voxel_size is None:
            c.mapping.voxel_size = a.max_range / 100.0  # load_config's rule
    if a.voxel_size is not None:
        c.mapping.voxel_size = a.voxel_size
    if a.initial_threshold is not None:
        c.adaptive_threshold.initial_threshold = a.initial_threshold
    if a.min_motion_th is not None:
        c.adaptive_threshold.min_motion_th = a.min_motion_th
    return c


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", type=Path, required=True, help="a dataset written with --kitti")
    ap.add_argument("--split", default="all", choices=SPLITS, help="score only this split's sequences (default: all)")
    ap.add_argument("--out", type=Path, default=None, help="also write the report here (JSON)")
    ap.add_argument("--check-truth", action="store_true",
                    help="score each sequence's poses.txt through the absolute-to-relative conversion (T_error ~ 0)")
    ap.add_argument("--max-range", type=float, default=None, help="m (KISS-ICP default: 100; sets voxel = range / 100)")
    ap.add_argument("--voxel-size", type=float, default=None, help="m (KISS-ICP default: max range / 100)")
    ap.add_argument("--initial-threshold", type=float, default=None, help="m (KISS-ICP default: 2)")
    ap.add_argument("--min-motion-th", type=float, default=None, help="m (KISS-ICP default: 0.1)")
    a = ap.parse_args()
    cfg = config(a)
    t0 = time.time()
    rows = []
    for e in entries(a.data, a.split):
        d = a.data / e["path"]
        targets = np.load(d / "tensors" / "targets.npy")
        ts = time.time()
        if a.check_truth:
            poses = kitti_poses(d / "poses.txt")
        else:
            scans = GenericDataset(d / "velodyne")
            if len(scans) != len(targets) + 1:
                raise ValueError(f"{d}: {len(scans)} scans for {len(targets)} pairs")
            odometry, poses = KissICP(config=cfg), []
            for k in range(len(scans)):
                frame, timestamps = scans[k]
                odometry.register_frame(frame, timestamps)
                poses.append(odometry.last_pose.copy())
            poses = np.array(poses)
        if len(poses) != len(targets) + 1:
            raise ValueError(f"{d}: {len(poses)} poses for {len(targets)} pairs")
        row = score(e["name"], relative_from_absolute(poses), targets)
        row["seconds"] = round(time.time() - ts, 1)
        rows.append(row)
        print(f"{row['name']}: T_error {row['t_error_pct']:.2f} %, rpy MAE "
              + " / ".join(f"{v:.3f}" for v in row["rpy_mae_deg"]) + f" deg, {row['seconds']} s", flush=True)
    if not rows:
        raise SystemExit(f"no sequences in split {a.split} under {a.data}")
    import kiss_icp
    report = {
        "data": str(a.data),
        "split": a.split,
        "estimator": "truth through the conversion (check)" if a.check_truth else "KISS-ICP",
        "kiss_icp_version": getattr(kiss_icp, "__version__", None),
        "config": cfg.model_dump(),
        "seconds": round(time.time() - t0),
        "summary": summary(rows),
        "per_sequence": rows,
    }
    emit(report, a.out)


if __name__ == "__main__":
    main()
