"""Golden outputs of the shipped models, computed by onnxruntime (a runtime independent of
the engine's tract), for the verification crate's `golden` check.

    .venv/bin/python golden.py --data ../../out/dataset --sequence lunar-descent-t35-r0 \
        --name lunar --models ../flight.onnx ../cnn_only.onnx --out ../golden

Writes, per input set, `<name>_inputs.npz` (`image` [F, 1, 6H, W] float32: F consecutive pairs of a
test sequence, as the Rust projector made them; `align` [F, 9] float32: their direct-alignment
features, the contract-2 models' `align` input) and, per model, `<model>_outputs.npz`
(`pose` [F, 12] and, for stateful models, `h0`, `c0`, `h1`, `c1` [F, layers, 1, hidden]:
the state chained from zero, h0 of frame k = h1 of frame k-1). `manifest.json` records the
models' SHA-256, the source sequence, the runtime's version, the tolerances and where each
set's `align` came from.

The `align` of an input set already in `--out` whose images are these pairs is kept: the
shipped sets hold onnxruntime's features on the contract-1 graphs the networks were trained
with (split_alignment.py), the oracle that the verification crate holds lidarpose-core's
stage to. Otherwise it is the dataset's `tensors/align.npy` rows of the chosen pairs (the
core's own stage: against those the crate's alignment check only compares the core with
itself).
"""
import argparse
import hashlib
import json
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort

from contract import boresight_plane


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def meta(model_path: Path) -> dict:
    return {p.key: p.value for p in onnx.load(str(model_path), load_external_data=False).metadata_props}


def input_names(model_path: Path) -> list:
    return [i.name for i in onnx.load(str(model_path), load_external_data=False).graph.input]


def run(model_path: Path, images: np.ndarray, align) -> dict:
    """onnxruntime over the pairs, one at a time; `align` [F, 9] for a contract-2 model."""
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    sess = ort.InferenceSession(str(model_path), opts, providers=["CPUExecutionProvider"])
    names = [i.name for i in sess.get_inputs()]
    if "align" in names and align is None:
        raise SystemExit(f"{model_path}: takes align, and the input set has none")

    def frame(k):
        feeds = {"image": images[k][None]}
        if "align" in names:
            feeds["align"] = align[k][None]
        return feeds

    out = {"pose": []}
    if "h0" in names:
        shape = [d for d in sess.get_inputs()[names.index("h0")].shape]
        h = np.zeros(shape, np.float32)
        c = np.zeros(shape, np.float32)
        for k in ("h0", "c0", "h1", "c1"):
            out[k] = []
        for i in range(len(images)):
            pose, h1, c1 = sess.run(["pose", "h1", "c1"], {**frame(i), "h0": h, "c0": c})
            for k, v in (("h0", h), ("c0", c), ("pose", pose[0]), ("h1", h1), ("c1", c1)):
                out[k].append(v)
            h, c = h1, c1
    else:
        for i in range(len(images)):
            out["pose"].append(sess.run(["pose"], frame(i))[0][0])
    return {k: np.stack(v).astype(np.float32) for k, v in out.items()}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", type=Path, required=True)
    ap.add_argument("--sequence", required=True, help="a test-split sequence name")
    ap.add_argument("--name", required=True, help="name of the input set")
    ap.add_argument("--models", type=Path, nargs="+", required=True)
    ap.add_argument("--frames", type=int, default=50)
    ap.add_argument("--start", type=int, default=20)
    ap.add_argument("--out", type=Path, required=True)
    a = ap.parse_args()
    index = json.loads((a.data / "index.json").read_text())
    entry = next((e for e in index if e["name"] == a.sequence), None)
    if entry is None:
        raise SystemExit(f"{a.sequence}: not in {a.data / 'index.json'}")
    tensors = a.data / entry["path"] / "tensors"
    images = np.load(tensors / "images.npy")[a.start : a.start + a.frames]
    if len(images) != a.frames:
        raise SystemExit(f"{a.sequence} has fewer than {a.start + a.frames} pairs")
    projection = json.loads((tensors / "projection.json").read_text())
    a.out.mkdir(parents=True, exist_ok=True)
    manifest_path = a.out / "manifest.json"
    manifest = json.loads(manifest_path.read_text()) if manifest_path.exists() else {"inputs": {}, "models": {}}
    manifest["runtime"] = f"onnxruntime {ort.__version__} (CPUExecutionProvider, 1 thread)"
    # |tract - ort| <= f32_abs + f32_rel * |ort| (the LSTM cell state reaches |c| ~ 32); the
    # core's alignment features against the set's `align`: [abs, rel] (kept if set).
    manifest["tolerance"] = {**manifest.get("tolerance", {}), "f32_abs": 1e-5, "f32_rel": 1e-6}
    manifest["tolerance"].setdefault("align", [1e-5, 1e-4])
    inputs_file = f"{a.name}_inputs.npz"
    images = np.ascontiguousarray(images, dtype=np.float32)
    align, align_source = None, None
    if (a.out / inputs_file).exists():
        with np.load(a.out / inputs_file) as saved:
            if "align" in saved and np.array_equal(saved["image"], images):
                align = saved["align"]
                align_source = manifest["inputs"].get(a.name, {}).get("align_source") or manifest.get(
                    "align_source", f"kept from the earlier {inputs_file}")
    exported = np.load(tensors / "align.npy")[a.start : a.start + a.frames] if (tensors / "align.npy").exists() else None
    if align is None and exported is not None:
        align = exported
        align_source = (f"lidarpose dataset: {entry['path']}/tensors/align.npy, pairs {a.start}.."
                        f"{a.start + a.frames - 1} (lidarpose-core's align stage)")
    elif align is not None and exported is not None and exported.shape == align.shape:
        print(f"{a.name}: the dataset's align.npy is within {np.abs(exported - align).max():.2g} of the kept features")
    if align is not None and align.shape != (a.frames, 9):
        raise SystemExit(f"{inputs_file}: align has shape {align.shape}, want [{a.frames}, 9]")
    aligned = [m for m in a.models if "align" in input_names(m)]
    if aligned and align is None:
        raise SystemExit(f"{', '.join(map(str, aligned))} take align: re-export the dataset: "
                         f"{tensors / 'align.npy'} is missing")
    for m in aligned:
        md = meta(m)
        if int(md["lidarpose.align_plane"]) != boresight_plane(projection):
            raise SystemExit(f"{m}: align_plane {md['lidarpose.align_plane']} is not the projection's boresight plane")
    arrays = {"image": images}
    if align is not None:
        arrays["align"] = np.ascontiguousarray(align, dtype=np.float32)
    np.savez_compressed(a.out / inputs_file, **arrays)
    manifest["inputs"][a.name] = {
        "file": inputs_file,
        "sequence": a.sequence,
        "scenario": entry["scenario"],
        "split": entry["split"],
        "first_pair": a.start,
        "frames": a.frames,
        "projection": projection,
    }
    if align_source:
        manifest["inputs"][a.name]["align_source"] = align_source
        print(f"{a.name}: align from {align_source}")
    for m in a.models:
        outputs = run(m, images, align)
        out_file = f"{m.stem}_outputs.npz"
        np.savez_compressed(a.out / out_file, **outputs)
        md = meta(m)
        for key in ("plane_h", "plane_w"):
            if int(md[f"lidarpose.{key}"]) != projection[key]:
                raise SystemExit(f"{m}: {key} differs from the input set's projection")
        manifest["models"][m.name] = {
            "sha256": sha256(m),
            "inputs": a.name,
            "outputs": out_file,
            "stateful": "h0" in outputs,
        }
        print(f"{m.name}: {a.frames} frames, |pose| max {np.abs(outputs['pose']).max():.4g}")
    manifest_path.write_text(json.dumps(manifest, indent=1) + "\n")


if __name__ == "__main__":
    main()
