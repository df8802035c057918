"""tract against onnxruntime on the same shipped model, the same inputs, one thread, one
core, interleaved in one run (issue #18, target 1): each round times onnxruntime's
`InferenceSession.run` and then tract's plan (`capi/examples/profile_ops.rs --bench`, the
plan the engine runs), `--runs` calls each after 10 warm-up calls. The inputs are the golden
input set's first frame (`image`, its `align` features and zero state), written as raw f32
files for tract. Prints min and median per round and overall, and the ratios
tract / onnxruntime. Outside CI (it needs onnxruntime):

    python3 -m venv out/pyenv && out/pyenv/bin/pip install onnxruntime==1.31.1 numpy==2.4.6
    cargo build --release -p lidarpose-capi --example profile_ops
    taskset -c 1 out/pyenv/bin/python verification/scripts/ort_compare.py models/flight.onnx
"""
import argparse
import json
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np
import onnxruntime as ort

ROOT = Path(__file__).resolve().parents[2]


def golden_inputs(model: Path, golden: Path, sess: ort.InferenceSession) -> dict:
    manifest = json.loads((golden / "manifest.json").read_text())
    entry = manifest["models"][model.name]
    npz = np.load(golden / manifest["inputs"][entry["inputs"]]["file"])
    feeds = {}
    for i in sess.get_inputs():
        if i.name == "image":
            feeds[i.name] = npz["image"][0][None].astype(np.float32)
        elif i.name == "align":
            feeds[i.name] = npz["align"][0][None].astype(np.float32)
        else:
            feeds[i.name] = np.zeros(i.shape, np.float32)
    return feeds


def time_ort(sess, feeds, runs):
    for _ in range(10):
        sess.run(None, feeds)
    t = []
    for _ in range(runs):
        s = time.perf_counter()
        sess.run(None, feeds)
        t.append((time.perf_counter() - s) * 1e3)
    return min(t), float(np.median(t))


def time_tract(exe, model, files, runs):
    cmd = [str(exe), str(model), str(runs), "--bench"] + [a for f in files for a in ("--input", f)]
    out = json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout)
    return out["min_ms"], out["median_ms"]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("model", type=Path)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--runs", type=int, default=300)
    ap.add_argument("--tract-exe", type=Path, default=ROOT / "target/release/examples/profile_ops",
                    help="the profile_ops example (built with `cargo build --release -p lidarpose-capi --example profile_ops`)")
    ap.add_argument("--golden", type=Path, default=ROOT / "models/golden",
                    help="the golden folder whose manifest names the model's input set")
    a = ap.parse_args()
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    opts.inter_op_num_threads = 1
    sess = ort.InferenceSession(str(a.model), opts, providers=["CPUExecutionProvider"])
    feeds = golden_inputs(a.model, a.golden, sess)
    with tempfile.TemporaryDirectory() as tmp:
        files = []
        for i in sess.get_inputs():
            f = Path(tmp) / f"{i.name}.f32"
            f.write_bytes(np.ascontiguousarray(feeds[i.name], dtype="<f4").tobytes())
            files.append(str(f))
        rows = []
        for r in range(a.rounds):
            o = time_ort(sess, feeds, a.runs)
            t = time_tract(a.tract_exe, a.model, files, a.runs)
            rows.append((o, t))
            print(f"round {r + 1}: onnxruntime min {o[0]:.3f} median {o[1]:.3f} ms | tract min {t[0]:.3f} median {t[1]:.3f} ms")
    o_min = min(r[0][0] for r in rows)
    o_med = float(np.median([r[0][1] for r in rows]))
    t_min = min(r[1][0] for r in rows)
    t_med = float(np.median([r[1][1] for r in rows]))
    print(f"{a.model.name}: onnxruntime {ort.__version__} min {o_min:.3f} ms, median {o_med:.3f} ms; "
          f"tract min {t_min:.3f} ms, median {t_med:.3f} ms; tract/onnxruntime: min {t_min / o_min:.2f}, median {t_med / o_med:.2f}")


if __name__ == "__main__":
    main()
