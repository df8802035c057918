"""The dataset written by `lidarpose dataset` (tensors made by the Rust projector and, for
the alignment presets, the Rust direct alignment: the one implementation of the
preprocessing), loaded per split and scenario.

Targets are the eq. 3 relative poses in metres; for a range-scaled projection the
translation is divided by the pair's scale, so the network predicts it in units of s and
the engine multiplies back.
"""
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ALIGN_FEATURES = 9  # presets.ALIGN_FEATURES (kept torch-free here)


@dataclass
class Sequence:
    name: str
    images: np.ndarray  # [N, 1, 6H, W] float32
    targets: np.ndarray  # [N, 12] float32, network units
    scales: np.ndarray  # [N] float32
    targets_m: np.ndarray  # [N, 12] float32, metres
    # [N, 9] float32: the direct alignment's raw features of each pair (lidarpose-core's
    # `align` stage, the contract-2 `align` input); None where not loaded.
    align: np.ndarray | None = None


def projection_of(root: Path, split: str, scenario: str):
    """The projection config of a split and scenario's first sequence (without loading any)."""
    for e in json.loads((root / "index.json").read_text()):
        if e["split"] == split and e["scenario"] == scenario:
            return json.loads((root / e["path"] / "tensors" / "projection.json").read_text())
    raise ValueError(f"no {scenario} sequences in split {split} under {root}")


def load(root: Path, split: str, scenario: str, align: bool = False):
    """The sequences of one split and scenario, and their projection config; with `align`,
    each pair's alignment features too (`tensors/align.npy`, written by the dataset exporter
    with the scenario's sensor profile)."""
    index = json.loads((root / "index.json").read_text())
    seqs, projection = [], None
    for e in index:
        if e["split"] != split or e["scenario"] != scenario:
            continue
        d = root / e["path"] / "tensors"
        p = json.loads((d / "projection.json").read_text())
        if projection is None:
            projection = p
        elif p != projection:
            raise ValueError(f"{d}: projection differs from the rest of the split")
        targets_m = np.load(d / "targets.npy").astype(np.float32)
        scales = np.load(d / "scales.npy").astype(np.float32)
        targets = targets_m.copy()
        if p["normalization"] == "range_scaled":
            targets[:, 9:] /= scales[:, None]
        images = np.load(d / "images.npy")
        feats = None
        if align:
            if not (d / "align.npy").exists():
                raise FileNotFoundError(f"{d}: re-export the dataset: tensors/align.npy is missing "
                                        "(the alignment presets read the Rust stage's features)")
            feats = np.load(d / "align.npy").astype(np.float32)
            if feats.shape != (len(images), ALIGN_FEATURES):
                raise ValueError(f"{d}: align.npy has shape {feats.shape}, images.npy {len(images)} pairs "
                                 f"(want [{len(images)}, {ALIGN_FEATURES}])")
        seqs.append(Sequence(e["name"], images, targets, scales, targets_m, feats))
    if not seqs:
        raise ValueError(f"no {scenario} sequences in split {split} under {root}")
    return seqs, projection
