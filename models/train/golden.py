"""Golden outputs of the shipped models, computed by onnxruntime (a runtime independent of
the engine's tract), for the verification crate's `golden` check.

    .venv/bin/python golden.py --data ../../out/dataset --sequence lunar-descent-t35-r0 \
        --name lunar --models ../flight.onnx ../cnn_only.onnx --out ../golden

Writes, per input set, `<name>_inputs.npz` (`image` [F, 1, 6H, W] float32: F consecutive pairs of a
test sequence, as the Rust projector made them) and, per model, `<model>_outputs.npz`
(`pose` [F, 12] and, for stateful models, `h0`, `c0`, `h1`, `c1` [F, layers, 1, hidden]:
the state chained from zero, h0 of frame k = h1 of frame k-1). `manifest.json` records the
models' SHA-256, the source sequence, the runtime's version and the tolerances.
"""
import argparse
import hashlib
import json
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def meta(model_path: Path) -> dict:
    return {p.key: p.value for p in onnx.load(str(model_path), load_external_data=False).metadata_props}


def run(model_path: Path, images: np.ndarray) -> dict:
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    sess = ort.InferenceSession(str(model_path), opts, providers=["CPUExecutionProvider"])
    names = [i.name for i in sess.get_inputs()]
    out = {"pose": []}
    if "h0" in names:
        shape = [d for d in sess.get_inputs()[names.index("h0")].shape]
        h = np.zeros(shape, np.float32)
        c = np.zeros(shape, np.float32)
        for k in ("h0", "c0", "h1", "c1"):
            out[k] = []
        for img in images:
            pose, h1, c1 = sess.run(["pose", "h1", "c1"], {"image": img[None], "h0": h, "c0": c})
            for k, v in (("h0", h), ("c0", c), ("pose", pose[0]), ("h1", h1), ("c1", c1)):
                out[k].append(v)
            h, c = h1, c1
    else:
        for img in images:
            out["pose"].append(sess.run(["pose"], {"image": img[None]})[0][0])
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
    # |tract - ort| <= f32_abs + f32_rel * |ort| (the LSTM cell state reaches |c| ~ 32).
    manifest["tolerance"] = {"f32_abs": 1e-5, "f32_rel": 1e-6}
    inputs_file = f"{a.name}_inputs.npz"
    np.savez_compressed(a.out / inputs_file, image=np.ascontiguousarray(images, dtype=np.float32))
    manifest["inputs"][a.name] = {
        "file": inputs_file,
        "sequence": a.sequence,
        "scenario": entry["scenario"],
        "split": entry["split"],
        "first_pair": a.start,
        "frames": a.frames,
        "projection": projection,
    }
    for m in a.models:
        outputs = run(m, images)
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
