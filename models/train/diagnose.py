"""The measurements behind results/earlier-design.md ("Why the earlier design fell short"), on a split
(validation by default): the T_error of ground truth with its rotations removed, the spread of
the per-frame translation against that of the rotation, and how well one image statistic (the
masked mean depth change of the XY plane) predicts the boresight translation.

    .venv/bin/python diagnose.py --data ../../out/ds240

With `--checkpoint`, instead: where that model's drift comes from on its scenario (results/drone-why-short.md,
"Why the drone is still short"): its T_error with the true rotations put in, with the true
translations, and with its own values in one translation axis at a time, and per axis the
spread of its translation error beside that of the motion.

    .venv/bin/python diagnose.py --data ../../out/dsdrone240 --checkpoint runs/flight-drone/best.pt

With `--readout`, instead: the drone's direct alignment (the `-sparse` levels) run on the listed
planes (0 XY, 1 XZ, 2 YZ) of every pair, its features' linear readout fitted by least squares on
the training split and scored on the split (results/drone-why-short.md: the
open floor against the arena): T_error, T_error with the true rotations, and the correlation of
each translation axis with the truth. On the boresight plane alone with consecutive pairs the
features are the dataset's (`tensors/align.npy`, lidarpose-core's stage); other planes and
`--stride` need pairs the dataset does not export, and run the PyTorch prototype of the
stage (align.py, used by nothing else).

    .venv/bin/python diagnose.py --data ../../out/dsarena240 --readout 2

With `--stride N` beside `--readout`, the pairs are N sweeps apart instead of consecutive
(sweeps k and k + N, their relative pose the product of the N between): whether a longer
baseline, more motion per pair, lets the alignment resolve what one sweep does not. The pairs
are built from the dataset's own planes, which `strided` checks are per sweep.

    .venv/bin/python diagnose.py --data ../../out/dsdrone240 --readout 2 --stride 5
"""
import argparse
from pathlib import Path

import numpy as np

import data
import metrics


def decomposition(checkpoint, root, split):
    """The drift of a checkpoint's predictions, split by what they get wrong."""
    import torch

    from export import load
    from train import inputs, run_sequence, to_metres

    model, ck = load(checkpoint)
    scenario = "lunar-descent" if ck["projection"]["normalization"] == "range_scaled" else "drone-mockup"
    seqs, projection = data.load(root, split, scenario, model.takes_align)
    torch.set_num_threads(2)
    rows, err, gt = [], [], []
    for s in seqs:
        pred = to_metres(run_sequence(model, s, inputs([s])), s, projection)
        truth = s.targets_m

        def drift(cols):
            """T_error with the prediction in `cols` and the truth elsewhere."""
            mixed = truth.copy()
            mixed[:, cols] = pred[:, cols]
            return metrics.trajectory_errors(mixed, truth)["t_error_pct"]

        rows.append([drift(list(range(12))), drift([9, 10, 11]), drift(list(range(9)))] + [drift([9 + i]) for i in range(3)])
        err.append(pred[:, 9:] - truth[:, 9:])
        gt.append(truth[:, 9:])
    m = np.mean(rows, axis=0)
    print(f"{checkpoint} on {scenario} ({split}, {len(seqs)} sequences), T_error mean %:")
    print(f"  as predicted {m[0]:.2f}; with the true rotations {m[1]:.2f}; with the true translations {m[2]:.2f}")
    print(f"  only one translation axis predicted: x {m[3]:.2f}, y {m[4]:.2f}, z {m[5]:.2f}")
    e, g = np.concatenate(err), np.concatenate(gt)
    print(f"  per-frame translation error std (m) {e.std(axis=0).round(5)} against the motion's {g.std(axis=0).round(5)}")


def strided(seqs, n):
    """The sequences' pairs taken n sweeps apart: sweep a's planes (the older half of pair a)
    beside sweep a + n's (the newer half of pair a + n - 1), their relative pose
    rel(a + n - 1) ... rel(a) (eq. 1). Refuses a dataset whose pair k's newer half is not
    pair k + 1's older half (a projection that is not per sweep)."""
    out = []
    for s in seqs:
        half = s.images.shape[2] // 2
        if n > 1 and not np.array_equal(s.images[:-1, :, half:], s.images[1:, :, :half]):
            raise ValueError(f"{s.name}: the pair's planes are not per sweep; --stride needs them")
        if len(s.images) < n:
            raise ValueError(f"{s.name}: {len(s.images)} pairs, fewer than the stride {n}")
        ims = [np.concatenate([s.images[a, :, :half], s.images[a + n - 1, :, half:]], axis=1)
               for a in range(0, len(s.images) - n + 1, n)]
        rel = metrics.strided(s.targets_m, n)
        out.append(data.Sequence(s.name, np.stack(ims), rel, np.ones(len(rel), np.float32), rel))
    return out


def prototype_features(projection, planes):
    """Per sequence, the alignment features of its pairs on `planes` by the PyTorch prototype
    of the core's stage (align.py, with the -sparse levels): for the pairs and planes that
    the dataset does not export."""
    import torch

    from align import DirectAlignment
    from presets import SPARSE_LEVELS

    h, w = projection["plane_h"], projection["plane_w"]
    layers = [DirectAlignment(h, w, SPARSE_LEVELS, p) for p in planes]

    def features(s):
        pairs = torch.from_numpy(np.ascontiguousarray(s.images)).float().reshape(-1, 2, 3, h, w)
        with torch.no_grad():
            return torch.cat([torch.cat([layer(b[:, 0], b[:, 1]) for layer in layers], dim=1)
                              for b in pairs.split(256)]).double().numpy()

    return features


def readout(root, split, planes, stride=1):
    """T_error of the alignment features' least-squares readout (drone, fitted on train), on
    pairs `stride` sweeps apart."""
    import torch

    from presets import boresight_plane

    torch.set_num_threads(2)
    projection = data.projection_of(root, "train", "drone-mockup")
    if stride == 1 and planes == [boresight_plane(projection)]:
        # The dataset's features: the core's stage with the drone profile's (-sparse) levels.
        train, _ = data.load(root, "train", "drone-mockup", align=True)
        scored, _ = data.load(root, split, "drone-mockup", align=True)
        source, features = "the dataset's (tensors/align.npy)", lambda s: s.align.astype(np.float64)
    else:
        train, _ = data.load(root, "train", "drone-mockup")
        scored, _ = data.load(root, split, "drone-mockup")
        train, scored = strided(train, stride), strided(scored, stride)
        source, features = "the PyTorch prototype's (align.py)", prototype_features(projection, planes)

    x = np.concatenate([features(s) for s in train])
    mean, std = x.mean(axis=0), x.std(axis=0) + 1e-12

    def design(f):
        return np.concatenate([np.clip((f - mean) / std, -8.0, 8.0), np.ones((len(f), 1))], axis=1)

    coef = np.linalg.lstsq(design(x), np.concatenate([s.targets_m for s in train]), rcond=None)[0]
    rows = []
    for s in scored:
        pred, truth = design(features(s)) @ coef, s.targets_m
        true_rot = np.concatenate([truth[:, :9], pred[:, 9:]], axis=1)
        rows.append([metrics.trajectory_errors(pred, truth)["t_error_pct"],
                     metrics.trajectory_errors(true_rot, truth)["t_error_pct"]]
                    + [np.corrcoef(pred[:, 9 + i], truth[:, 9 + i])[0, 1] for i in range(3)])
    m = np.mean(rows, axis=0)
    print(f"alignment readout of planes {planes}, stride {stride}, on {root} ({split}, {len(scored)} sequences; "
          f"features: {source}): T_error mean {m[0]:.2f} %, with the true rotations {m[1]:.2f} %; "
          f"translation correlation x / y / z {m[2]:.2f} / {m[3]:.2f} / {m[4]:.2f}")
    spread = 1000 * np.concatenate([s.targets_m[:, 9:] for s in scored]).std(axis=0)
    print(f"  the motion's spread per pair x / y / z (mm): {' / '.join(f'{v:.1f}' for v in spread)}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", type=Path, required=True)
    ap.add_argument("--split", default="val")
    ap.add_argument("--checkpoint", type=Path, default=None, help="also decompose this model's drift")
    ap.add_argument("--readout", default=None, help="planes to align, e.g. 2 or 0,1,2 (drone datasets)")
    ap.add_argument("--stride", type=int, default=1, help="with --readout: pairs this many sweeps apart")
    a = ap.parse_args()
    if a.stride < 1:
        ap.error("--stride must be at least 1")
    if a.stride != 1 and not a.readout:
        ap.error("--stride applies to --readout only")
    if a.readout:
        readout(a.data, a.split, [int(p) for p in a.readout.split(",")], a.stride)
        return
    if a.checkpoint:
        decomposition(a.checkpoint, a.data, a.split)
        return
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
