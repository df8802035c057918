"""Export a trained preset to ONNX per the model contract (DESIGN.md), version 2:
inputs `image` [1,1,6H,W], for the alignment presets `align` [1,9] (the raw features of
lidarpose-core's direct alignment, computed by the engine before the graph), and for the
LSTM presets `h0`, `c0` [layers,1,hidden]; outputs `pose` [1,12] (eq. 3, raw: R
column-major, t in metres or in units of the pair scale) and `h1`, `c1`. metadata_props
carry the contract version, the projection, the input modality (`lidarpose.modality`: depth,
or rse with `lidarpose.rse_sensor` and `lidarpose.rse_focal`, issue #21) and, with an
alignment, the stage's plane and pyramid (`lidarpose.align_plane`, `lidarpose.align_levels`).

    .venv/bin/python export.py --checkpoint runs/flight-lunar/best.pt --out ../flight.onnx
"""
import argparse
import json
from pathlib import Path

import onnx
import torch

from contract import CONTRACT
from presets import align_levels, boresight_plane, build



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
    args, inputs, outputs = [torch.zeros(1, 1, h6, w)], ["image"], ["pose"]
    if model.takes_align:
        args.append(model.align_mean.reshape(1, -1).clone())
        inputs.append("align")
    if model.lstm is not None:
        layers, hidden = model.preset.lstm_layers, model.preset.lstm_hidden
        args += [torch.zeros(layers, 1, hidden), torch.zeros(layers, 1, hidden)]
        inputs += ["h0", "c0"]
        outputs += ["h1", "c1"]
    args = tuple(args)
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
    # The input modality (issue #21): what the engine's input stage makes from the points.
    meta["lidarpose.modality"] = p.get("modality", "depth")
    if meta["lidarpose.modality"] == "rse":
        # The flash grid the range, slope and elevation images are made on.
        meta["lidarpose.rse_sensor"] = "x".join(str(v) for v in p["rse_sensor"])
        meta["lidarpose.rse_focal"] = json.dumps(p["rse_focal"])
    if model.takes_align:
        # The engine's alignment stage: the boresight plane (0 XY, 1 XZ, 2 YZ) and the
        # pyramid, "cell x steps" per level, coarse to fine.
        meta["lidarpose.align_plane"] = str(boresight_plane(p))
        meta["lidarpose.align_levels"] = align_levels(model.preset)
        # What the stage makes of the plane: the rse range image becomes the boresight depth.
        meta["lidarpose.align_input"] = "orthographic_depth" if meta["lidarpose.modality"] == "rse" else "plane"
    for k, v in meta.items():
        entry = m.metadata_props.add()
        entry.key, entry.value = k, v
    onnx.checker.check_model(m)
    onnx.save(m, str(out))
    check_against_torch(model, args, inputs, out)
    return out.stat().st_size


def check_against_torch(model, args, names, out: Path):
    """The exported graph must reproduce the PyTorch model (on a random image, alignment
    features and state)."""
    import numpy as np
    import onnxruntime as ort

    g = torch.Generator().manual_seed(0)
    probe = []
    for name, a in zip(names, args):
        if name == "image":
            probe.append(torch.rand(a.shape, generator=g))
        elif name == "align":
            # Raw features about the training split's spread (some past the ±8 clamp).
            probe.append(model.align_mean + model.align_std * 3.0 * torch.randn(a.shape, generator=g))
        else:
            probe.append(torch.rand(a.shape, generator=g) * 0.2)
    probe = tuple(probe)
    with torch.no_grad():
        want = model(*probe)
    want = want if isinstance(want, tuple) else (want,)
    sess = ort.InferenceSession(str(out), providers=["CPUExecutionProvider"])
    if [i.name for i in sess.get_inputs()] != list(names):
        raise SystemExit(f"{out}: inputs {[i.name for i in sess.get_inputs()]}, the contract has {list(names)}")
    feeds = {n: p.numpy() for n, p in zip(names, probe)}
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
