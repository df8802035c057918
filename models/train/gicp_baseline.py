"""The classical reference for a scenario: frame-to-frame GICP (small_gicp) on the
full-resolution scans of a dataset written with `--kitti`, scored with the same T_error as
the networks (metrics.trajectory_errors). It is what results/drone-why-short.md and the model
card's test-split table quote: no training, every sequence of the dataset.

    lidarpose dataset --out ../../out/dsdrone_kitti --trajectories 60 --scenario drone-mockup --kitti
    .venv/bin/python gicp_baseline.py --data ../../out/dsdrone_kitti

`--stride N` registers the scans N sweeps apart (0 with N, N with 2N, ...) instead of
consecutive ones, against the product of the N relative poses between them: whether a longer
baseline lets GICP resolve what one sweep does not.

`--init truth` starts every registration at the true relative pose instead of the previous
estimate: if GICP then still drifts, the bias is in its cost's minimum, not in its
convergence.

`--split test` scores only the sequences `index.json` puts in that split (the ones
data.load, and so train.py and evaluate.py, call test: the drone test split is terrains 1005,
1011, 1029, 1031, 1033 and 1039 of the 240-trajectory dataset); the default is every
sequence. The report adds evaluate.py's summary (mean e^T, roll/pitch/yaw MAE and std, means
of the per-sequence figures) and one row per sequence; `--out` also writes it as JSON. The
drone test-split row (issue #19):

    lidarpose dataset --out ../../out/dsdrone240_kitti --trajectories 240 --scenario drone-mockup --kitti
    .venv/bin/python gicp_baseline.py --data ../../out/dsdrone240_kitti --split test --out ../../out/gicp_drone_test.json
"""
import argparse
import json
import time
from pathlib import Path

import numpy as np
import small_gicp

import metrics


SPLITS = ("all", "train", "val", "test")


def entries(data: Path, split: str, scenario: str | None = None):
    """index.json's sequences of a split ("all": every one), in its order, filtered as data.load
    filters them (by `split` and, when given, `scenario`)."""
    return [e for e in json.loads((data / "index.json").read_text())
            if (split == "all" or e["split"] == split) and (scenario is None or e["scenario"] == scenario)]


def score(name, pred, targets):
    """One sequence's row: metrics.trajectory_errors of the predicted eq. 3 poses [N, 12]
    against the truth, the same with the true rotations put in, and the per-axis translation
    errors."""
    pred, targets = np.asarray(pred, dtype=np.float32), np.asarray(targets, dtype=np.float32)
    true_rot = targets.copy()
    true_rot[:, 9:] = pred[:, 9:]
    e = metrics.trajectory_errors(pred, targets)
    return {
        "name": name,
        "pairs": len(pred),
        "t_error_pct": float(e["t_error_pct"]),
        "t_error_pct_with_true_rotation": float(metrics.trajectory_errors(true_rot, targets)["t_error_pct"]),
        "e_t_m": e["e_t_m"],
        "path_m": e["path_m"],
        "rpy_mae_deg": e["rpy_mae_deg"],
        "rpy_std_deg": e["rpy_std_deg"],
        "translation_abs_error_mm": (1000 * np.abs(pred[:, 9:] - targets[:, 9:]).mean(axis=0)).tolist(),
        "translation_std_mm": (1000 * targets[:, 9:].std(axis=0)).tolist(),
    }


def summary(rows):
    """The split's figures over per-sequence rows, aggregated as evaluate.py aggregates them."""
    return {
        "sequences": len(rows),
        "pairs": int(sum(r["pairs"] for r in rows)),
        "t_error_pct_mean": float(np.mean([r["t_error_pct"] for r in rows])),
        "t_error_pct_median": float(np.median([r["t_error_pct"] for r in rows])),
        "t_error_pct_mean_with_true_rotation": float(np.mean([r["t_error_pct_with_true_rotation"] for r in rows])),
        "e_t_m_mean": float(np.mean([r["e_t_m"] for r in rows])),
        "rpy_mae_deg": np.mean([r["rpy_mae_deg"] for r in rows], axis=0).tolist(),
        "rpy_std_deg": np.mean([r["rpy_std_deg"] for r in rows], axis=0).tolist(),
        "translation_abs_error_mm_per_axis": np.mean([r["translation_abs_error_mm"] for r in rows], axis=0).round(2).tolist(),
        "translation_std_mm_per_axis": np.mean([r["translation_std_mm"] for r in rows], axis=0).round(2).tolist(),
    }


def emit(report, out: Path | None):
    """Prints the report as JSON, and writes it to `out` when given."""
    text = json.dumps(report, indent=1)
    print(text)
    if out:
        out.write_text(text)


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
    ap.add_argument("--split", default="all", choices=SPLITS, help="score only this split's sequences (default: all)")
    ap.add_argument("--out", type=Path, default=None, help="also write the report here (JSON)")
    a = ap.parse_args()
    if a.stride < 1:
        ap.error("--stride must be at least 1")
    t0 = time.time()
    rows = []
    for e in entries(a.data, a.split):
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
        rows.append(score(e["name"], pred, targets))
    if not rows:
        raise SystemExit(f"no sequences in split {a.split} under {a.data}")
    s = summary(rows)
    report = {
        "data": str(a.data),
        "split": a.split,
        "sequences": len(rows),
        "registration": a.registration,
        "downsampling_m": a.downsampling,
        "max_correspondence_m": a.max_correspondence,
        "init": a.init,
        "stride": a.stride,
        "max_iterations": a.max_iterations,
        "epsilon": a.epsilon,
        "t_error_pct_mean": s["t_error_pct_mean"],
        "t_error_pct_median": s["t_error_pct_median"],
        "t_error_pct_mean_with_true_rotation": s["t_error_pct_mean_with_true_rotation"],
        "translation_abs_error_mm_per_axis": s["translation_abs_error_mm_per_axis"],
        "translation_std_mm_per_axis": s["translation_std_mm_per_axis"],
        "seconds": round(time.time() - t0),
        "summary": s,
        "per_sequence": rows,
    }
    emit(report, a.out)


if __name__ == "__main__":
    main()
