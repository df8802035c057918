"""Evaluate a checkpoint on a split (default: test, reported as measured, never tuned on):
per-scenario Table 5-style rows (T_error, e^T, roll/pitch/yaw MAE and std), the rotation error
against predicting no rotation, the translation error by range band, and the bias.

    .venv/bin/python evaluate.py --data ../../out/dataset --checkpoint runs/flight-lunar/best.pt

With `--readout-only` the checkpoint's preset is rebuilt untrained and only the direct
alignment's linear readout is fitted on the training split (train.init_readout): the
ablation that shows what the learned layers add to the geometric layer.

The alignment presets read the dataset's alignment features (`tensors/align.npy`).
"""
import argparse
import json
from pathlib import Path

import numpy as np
import torch

import data
import metrics
from export import load
from presets import PRESETS, build
from train import init_readout, inputs, run_sequence, target_normalization, to_metres


def angle_deg(v):
    r = metrics.relative(v)[:3, :3]
    return np.degrees(np.arccos(np.clip((np.trace(r) - 1) / 2, -1, 1)))


def rel_rot_err_deg(a, b):
    ra, rb = metrics.relative(a)[:3, :3], metrics.relative(b)[:3, :3]
    return np.degrees(np.arccos(np.clip((np.trace(ra.T @ rb) - 1) / 2, -1, 1)))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", type=Path, required=True)
    ap.add_argument("--checkpoint", type=Path, required=True)
    ap.add_argument("--split", default="test")
    ap.add_argument("--scenario", default=None)
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--readout-only", action="store_true", help="the alignment's linear readout alone, fitted on train")
    a = ap.parse_args()
    model, ck = load(a.checkpoint)
    scenario = a.scenario or ("lunar-descent" if ck["projection"]["normalization"] == "range_scaled" else "drone-mockup")
    aligned = bool(PRESETS[ck["preset"]].align)
    if a.readout_only:
        if not aligned:
            raise SystemExit(f"{ck['preset']} has no alignment to read out")
        train_seqs, _ = data.load(a.data, "train", scenario, align=True)
        mean, std = target_normalization(np.concatenate([s.targets for s in train_seqs]))
        model = build(ck["preset"], ck["projection"], mean, std)
        init_readout(model, train_seqs, mean, std)
        model.eval()
        ck = dict(ck, preset=ck["preset"] + " (alignment readout only)")
    seqs, projection = data.load(a.data, a.split, scenario, aligned)
    if projection != ck["projection"]:
        raise ValueError("the split was made with another projection than the model's")
    torch.set_num_threads(2)
    rows, rot_model, rot_zero, bands, resid = [], [], [], {}, []
    for s in seqs:
        pred = to_metres(run_sequence(model, s, inputs([s])), s, projection)
        rows.append(metrics.trajectory_errors(pred, s.targets_m))
        n = len(pred)
        for i, (p, g, sc) in enumerate(zip(pred, s.targets_m, s.scales)):
            rot_model.append(rel_rot_err_deg(p, g))
            rot_zero.append(angle_deg(g))
            err = np.linalg.norm(p[9:] - g[9:]) / max(np.linalg.norm(g[9:]), 1e-9)
            if projection["normalization"] == "range_scaled":
                # The pair scale is the median range, about the altitude.
                band = "range <100 m" if sc < 100 else "range 100-300 m" if sc < 300 else "range 300-1000 m" if sc < 1000 else "range >1000 m"
            else:
                # Metric (drone): thirds of the descent, 2.5 m down to 0.3 m.
                band = ("descent 1st third (high)", "descent 2nd third", "descent 3rd third (low)")[min(3 * i // n, 2)]
            bands.setdefault(band, []).append(err)
        resid.append(pred - s.targets_m)
    resid = np.concatenate(resid)
    report = {
        "checkpoint": str(a.checkpoint),
        "preset": ck["preset"],
        "split": a.split,
        "scenario": scenario,
        "sequences": len(seqs),
        "t_error_pct_mean": float(np.mean([r["t_error_pct"] for r in rows])),
        "t_error_pct_median": float(np.median([r["t_error_pct"] for r in rows])),
        "e_t_m_mean": float(np.mean([r["e_t_m"] for r in rows])),
        "rpy_mae_deg": np.mean([r["rpy_mae_deg"] for r in rows], axis=0).tolist(),
        "rpy_std_deg": np.mean([r["rpy_std_deg"] for r in rows], axis=0).tolist(),
        "rotation_error_deg_model": float(np.mean(rot_model)),
        "rotation_error_deg_no_rotation": float(np.mean(rot_zero)),
        "translation_rel_error_by_altitude_band": {k: float(np.mean(v)) for k, v in sorted(bands.items())},
        "bias_eq3": resid.mean(axis=0).tolist(),
    }
    text = json.dumps(report, indent=1)
    print(text)
    if a.out:
        a.out.write_text(text)


if __name__ == "__main__":
    main()
