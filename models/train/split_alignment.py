"""Moves the direct alignment out of a contract-1 model (issue #18): the graph from the
alignment's features on becomes a contract-2 model with the features as its `align` input
([1, 9], computed in flight by lidarpose-core's `align` stage), and the metadata names the
stage's plane and pyramid (`lidarpose.align_plane`, `lidarpose.align_levels`). The weights
are the trained ones, untouched; onnxruntime checks that the pair of graphs (the old graph's
alignment, then the new graph) reproduces the old graph on the golden inputs.

    .venv/bin/python split_alignment.py ../flight.onnx ../cnn_only.onnx ... --golden ../golden

It also writes the old graph's alignment features of each golden input set into that set's
`<name>_inputs.npz` (`align` [F, 9]): onnxruntime's, on the graph the network was trained
with, the oracle that the Rust stage is held to.
"""
import argparse
import json
from pathlib import Path

import numpy as np
import onnx
import onnx.utils
import onnxruntime as ort

from contract import CONTRACT, align_levels, boresight_plane
from presets import PRESETS


def features_tensor(model: onnx.ModelProto) -> str:
    """The alignment's output: the tensor that the standardization subtracts `align_mean` from."""
    for node in model.graph.node:
        if node.op_type == "Sub" and "align_mean" in node.input:
            return next(i for i in node.input if i != "align_mean")
    raise SystemExit("no alignment in this graph (no Sub of align_mean)")


def session(path: Path) -> ort.InferenceSession:
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    return ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])


def split(src: Path, tmp: Path):
    m = onnx.load(str(src))
    meta = {p.key: p.value for p in m.metadata_props}
    if meta.get("lidarpose.contract") != "1":
        raise SystemExit(f"{src}: contract {meta.get('lidarpose.contract')}, not 1")
    feat = features_tensor(m)
    inputs = [i.name for i in m.graph.input]
    outputs = [o.name for o in m.graph.output]
    net_in = [inputs[0], feat] + inputs[1:]
    net_path, align_path = tmp / f"{src.stem}.net.onnx", tmp / f"{src.stem}.align.onnx"
    onnx.utils.extract_model(str(src), str(net_path), net_in, outputs)
    onnx.utils.extract_model(str(src), str(align_path), [inputs[0]], [feat])
    net = onnx.load(str(net_path))
    for node in net.graph.node:
        node.input[:] = ["align" if i == feat else i for i in node.input]
    for vi in net.graph.input:
        if vi.name == feat:
            vi.name = "align"
    preset = PRESETS[meta["lidarpose.preset"]]
    levels = align_levels(preset.align)
    meta.update({
        "lidarpose.contract": CONTRACT,
        "lidarpose.align_plane": str(boresight_plane({"centre": json.loads(meta["lidarpose.centre"])})),
        "lidarpose.align_levels": levels,
    })
    del net.metadata_props[:]
    for k, v in meta.items():
        e = net.metadata_props.add()
        e.key, e.value = k, v
    net.producer_name = m.producer_name
    net.producer_version = m.producer_version
    onnx.checker.check_model(net)
    return net, align_path


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("models", type=Path, nargs="+")
    ap.add_argument("--golden", type=Path, required=True)
    ap.add_argument("--tmp", type=Path, default=Path("/tmp/lidarpose-split"))
    a = ap.parse_args()
    a.tmp.mkdir(parents=True, exist_ok=True)
    manifest = json.loads((a.golden / "manifest.json").read_text())
    for src in a.models:
        entry = manifest["models"][src.name]
        inputs_file = a.golden / manifest["inputs"][entry["inputs"]]["file"]
        net, align_path = split(src, a.tmp)
        saved = dict(np.load(inputs_file))
        images = saved["image"]
        align_sess = session(align_path)
        feats = np.stack([align_sess.run(None, {"image": img[None]})[0][0] for img in images]).astype(np.float32)
        if "align" in saved and not np.array_equal(saved["align"], feats):
            raise SystemExit(f"{inputs_file}: its align features differ from {src.name}'s alignment")
        # The pair of graphs reproduces the old graph on the golden inputs.
        new_path = a.tmp / f"{src.stem}.split.onnx"
        onnx.save(net, str(new_path))
        old, new = session(src), session(new_path)
        names = [i.name for i in old.get_inputs()]
        worst, state = 0.0, None
        for img, f in zip(images, feats):
            feeds = {"image": img[None]}
            if "h0" in names:
                shape = old.get_inputs()[1].shape
                state = state or (np.zeros(shape, np.float32), np.zeros(shape, np.float32))
                feeds.update(h0=state[0], c0=state[1])
            want = old.run(None, feeds)
            got = new.run(None, {**feeds, "align": f[None]})
            worst = max(worst, max(float(np.abs(g - w).max()) for g, w in zip(got, want)))
            if "h0" in names:
                state = (want[1], want[2])
        if worst > 1e-6:
            raise SystemExit(f"{src}: the split graph differs from the old one by {worst:.3g}")
        saved["align"] = feats
        np.savez_compressed(inputs_file, **saved)
        onnx.save(net, str(src))
        print(f"{src.name}: contract {CONTRACT}, {len(net.graph.node)} nodes, max |diff| {worst:.2g} over {len(images)} frames")


if __name__ == "__main__":
    main()
