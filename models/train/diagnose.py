"""The measurements behind MODEL_CARD.md's "Why the network alone falls short", on a split
(validation by default): the T_error of ground truth with its rotations removed, the spread of
the per-frame translation against that of the rotation, and how well one image statistic (the
masked mean depth change of the XY plane) predicts the boresight translation.

    .venv/bin/python diagnose.py --data ../../out/ds240
"""
import argparse
from pathlib import Path

import numpy as np

import data
import metrics


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", type=Path, required=True)
    ap.add_argument("--split", default="val")
    a = ap.parse_args()
    for scenario in ("lunar-descent", "drone-mockup"):
        seqs, proj = data.load(a.data, a.split, scenario)
        no_rot = [metrics.trajectory_errors(np.concatenate([np.tile(np.eye(3).reshape(-1), (len(s.targets_m), 1)),
                                                            s.targets_m[:, 9:]], axis=1), s.targets_m)["t_error_pct"]
                  for s in seqs]
        t = np.concatenate([s.targets for s in seqs])
        r = t[:, :9].reshape(-1, 3, 3).transpose(0, 2, 1)
        w = np.stack([r[:, 2, 1] - r[:, 1, 2], r[:, 0, 2] - r[:, 2, 0], r[:, 1, 0] - r[:, 0, 1]], 1) / 2
        print(f"{scenario} ({a.split}, {len(seqs)} sequences):")
        print(f"  ground-truth translation with identity rotations: T_error mean {np.mean(no_rot):.2f} %")
        print(f"  per-frame translation (network units) mean {t[:, 9:].mean(0).round(5)}, std {t[:, 9:].std(0).round(5)}")
        print(f"  per-frame rotation vector (rad) std {w.std(0).round(5)}")
        if proj["normalization"] != "range_scaled":
            continue  # the drone's boresight (Velodyne x) is not the XY plane's depth axis
        h = proj["plane_h"]
        dz = []
        for s in seqs:
            older, newer = s.images[:, 0, :h], s.images[:, 0, 3 * h : 4 * h]
            both = (older > 0) & (newer > 0)
            dz.append(np.array([(n[m] - o[m]).mean() if m.any() else 0.0 for o, n, m in zip(older, newer, both)]))
        dz = np.concatenate(dz)
        print(f"  masked mean XY-plane depth change vs t_z/s: correlation {np.corrcoef(dz, t[:, 11])[0, 1]:.3f}")


if __name__ == "__main__":
    main()
