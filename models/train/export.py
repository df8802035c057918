"""Export a trained preset to ONNX per the model contract (DESIGN.md):
inputs `image` [1,1,6H,W] and, for the LSTM presets, `h0`, `c0` [layers,1,hidden];
outputs `pose` [1,12] (eq. 3, raw: R column-major, t in metres or in units of the pair
scale) and `h1`, `c1`. metadata_props carry the contract version and the projection.

    .venv/bin/python export.py --checkpoint runs/flight-lunar/best.pt --out ../flight.onnx
"""
import argparse
import json
from pathlib import Path

import onnx
import torch

from presets import build

CONTRACT = "1"


def load(checkpoint: Path):
    ck = torch.load(checkpoint, map_location="cpu", weights_only=False)
    p = ck["projection"]
    model = build(ck["preset"], p, ck["mean"], ck["std"])
    model.load_state_dict(ck["state"])
    model.eval()
    return model, ck


def export(model, ck, out: Path):
    p = ck["projection"]
    h6, w = 6 * p["plane_h"], p["plane_w"]
    image = torch.zeros(1, 1, h6, w)
    if model.lstm is not None:
        layers, hidden = model.preset.lstm_layers, model.preset.lstm_hidden
        h0 = torch.zeros(layers, 1, hidden)
        args, inputs, outputs = (image, h0, h0.clone()), ["image", "h0", "c0"], ["pose", "h1", "c1"]
    else:
        args, inputs, outputs = (image,), ["image"], ["pose"]
    torch.onnx.export(model, args, str(out), input_names=inputs, output_names=outputs, opset_version=17, dynamo=False)
    m = onnx.load(str(out))
    meta = {
        "lidarpose.contract": CONTRACT,
        "lidarpose.preset": ck["preset"],
        "lidarpose.plane_h": str(p["plane_h"]),
        "lidarpose.plane_w": str(p["plane_w"]),
        "lidarpose.depth_cells": str(p["depth_cells"]),
        "lidarpose.q_f": repr(float(p["q_f"])),
        "lidarpose.centre": json.dumps(p["centre"]),
        "lidarpose.normalization": p["normalization"],
        "lidarpose.hysteresis": repr(float(p["hysteresis"])),
        "lidarpose.quantize_depth": str(p["quantize_depth"]).lower(),
        # How the engine turns the predicted translation into metres.
        "lidarpose.translation_scale": "pair_scale" if p["normalization"] == "range_scaled" else "metres",
        "lidarpose.seed": str(ck.get("seed", 0)),
        "lidarpose.epoch": str(ck.get("epoch", -1)),
    }
    for k, v in meta.items():
        entry = m.metadata_props.add()
        entry.key, entry.value = k, v
    onnx.checker.check_model(m)
    onnx.save(m, str(out))
    check_against_torch(model, args, out)
    return out.stat().st_size


def check_against_torch(model, args, out: Path):
    """The exported graph must reproduce the PyTorch model (on a random image and state)."""
    import numpy as np
    import onnxruntime as ort

    g = torch.Generator().manual_seed(0)
    probe = tuple(torch.rand(a.shape, generator=g) * (1.0 if i == 0 else 0.2) for i, a in enumerate(args))
    with torch.no_grad():
        want = model(*probe)
    want = want if isinstance(want, tuple) else (want,)
    sess = ort.InferenceSession(str(out), providers=["CPUExecutionProvider"])
    feeds = {i.name: p.numpy() for i, p in zip(sess.get_inputs(), probe)}
    got = sess.run(None, feeds)
    worst = max(float(np.abs(gv - wv.numpy()).max()) for gv, wv in zip(got, want))
    if worst > 1e-4:
        raise SystemExit(f"{out}: onnxruntime differs from PyTorch by {worst:.3g}")
    print(f"onnxruntime vs PyTorch: max |diff| {worst:.2g}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--checkpoint", type=Path, required=True)
    ap.add_argument("--out", type=Path, required=True)
    a = ap.parse_args()
    model, ck = load(a.checkpoint)
    size = export(model, ck, a.out)
    print(f"wrote {a.out} ({size / 1e6:.2f} MB)")


if __name__ == "__main__":
    main()
