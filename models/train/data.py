"""The dataset written by `lidarpose dataset` (tensors made by the Rust projector, the one
implementation of the preprocessing), loaded per split and scenario.

Targets are the eq. 3 relative poses in metres; for a range-scaled projection the
translation is divided by the pair's scale, so the network predicts it in units of s and
the engine multiplies back.
"""
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass
class Sequence:
    name: str
    images: np.ndarray  # [N, 1, 6H, W] float32
    targets: np.ndarray  # [N, 12] float32, network units
    scales: np.ndarray  # [N] float32
    targets_m: np.ndarray  # [N, 12] float32, metres


def load(root: Path, split: str, scenario: str):
    """The sequences of one split and scenario, and their projection config."""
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
        seqs.append(Sequence(e["name"], np.load(d / "images.npy"), targets, scales, targets_m))
    if not seqs:
        raise ValueError(f"no {scenario} sequences in split {split} under {root}")
    return seqs, projection
