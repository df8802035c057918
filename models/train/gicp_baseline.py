"""The classical reference for a scenario: frame-to-frame GICP (small_gicp) on the
full-resolution scans of a dataset written with `--kitti`, scored with the same T_error as
the networks (metrics.trajectory_errors). It is what MODEL_CARD.md's "Why the drone is still
short" quotes: no training, every sequence of the dataset.

    lidarpose dataset --out ../../out/dsdrone_kitti --trajectories 60 --scenario drone-mockup --kitti
    .venv/bin/python gicp_baseline.py --data ../../out/dsdrone_kitti

`--stride N` registers the scans N sweeps apart (0 with N, N with 2N, ...) instead of
consecutive ones, against the product of the N relative poses between them: whether a longer
baseline lets GICP resolve what one sweep does not.

`--init truth` starts every registration at the true relative pose instead of the previous
estimate: if GICP then still drifts, the bias is in its cost's minimum, not in its
convergence.
"""
import argparse
import json
import time
from pathlib import Path

import numpy as np
import small_gicp

import metrics


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", type=Path, required=True, help="a dataset written with --kitti")
    ap.add_argument("--registration", default="GICP", choices=["GICP", "VGICP", "ICP", "PLANE_ICP"])
    ap.add_argument("--downsampling", type=float, default=0.02, help="voxel size, m")
    ap.add_argument("--max-correspondence", type=float, default=0.1, help="m")
    ap.add_argument("--init", default="previous", choices=["previous", "truth"])
    # small_gicp's defaults (20 iterations, converged below 1 mm and 0.1° of update) stop
    # after one step at the drone's scale (about 1 cm and 0.5° per frame): measured, its
    # first runs here ended every registration at iteration 1.
    ap.add_argument("--max-iterations", type=int, default=100)
    ap.add_argument("--epsilon", type=float, default=1e-7, help="convergence: update below this (rad and m)")
    ap.add_argument("--stride", type=int, default=1, help="register scans this many sweeps apart")
    a = ap.parse_args()
    if a.stride < 1:
        ap.error("--stride must be at least 1")
    t0 = time.time()
    rows = []
    for e in json.loads((a.data / "index.json").read_text()):
        d = a.data / e["path"]
        # eq. 1's (R, T) from the older scan's frame into the newer's, one row per pair.
        consecutive = np.load(d / "tensors" / "targets.npy")
        targets = metrics.strided(consecutive, a.stride)
        scans = [np.fromfile(d / "velodyne" / f"{k:06d}.bin", dtype=np.float32).reshape(-1, 4)[:, :3].astype(np.float64)
                 for k in range(0, a.stride * len(targets) + 1, a.stride)]
        guess, pred = np.eye(4), []
        for k in range(1, len(scans)):
            # GICP's T_target_source with the older scan as the target is the inverse.
            init = np.linalg.inv(metrics.relative(targets[k - 1])) if a.init == "truth" else guess
            r = small_gicp.align(scans[k - 1], scans[k], init_T_target_source=init, registration_type=a.registration,
                                 downsampling_resolution=a.downsampling, max_correspondence_distance=a.max_correspondence,
                                 num_threads=2, max_iterations=a.max_iterations,
                                 rotation_epsilon=a.epsilon, translation_epsilon=a.epsilon)
            guess = r.T_target_source
            pred.append(metrics.eq3(np.linalg.inv(guess)))
        pred = np.array(pred, dtype=np.float32)
        true_rot = targets.copy()
        true_rot[:, 9:] = pred[:, 9:]
        rows.append((metrics.trajectory_errors(pred, targets)["t_error_pct"],
                     metrics.trajectory_errors(true_rot, targets)["t_error_pct"],
                     np.abs(pred[:, 9:] - targets[:, 9:]).mean(axis=0),
                     targets[:, 9:].std(axis=0)))
    report = {
        "data": str(a.data),
        "sequences": len(rows),
        "registration": a.registration,
        "downsampling_m": a.downsampling,
        "max_correspondence_m": a.max_correspondence,
        "init": a.init,
        "stride": a.stride,
        "max_iterations": a.max_iterations,
        "epsilon": a.epsilon,
        "t_error_pct_mean": float(np.mean([r[0] for r in rows])),
        "t_error_pct_median": float(np.median([r[0] for r in rows])),
        "t_error_pct_mean_with_true_rotation": float(np.mean([r[1] for r in rows])),
        "translation_abs_error_mm_per_axis": (1000 * np.mean([r[2] for r in rows], axis=0)).round(2).tolist(),
        "translation_std_mm_per_axis": (1000 * np.mean([r[3] for r in rows], axis=0)).round(2).tolist(),
        "seconds": round(time.time() - t0),
    }
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
