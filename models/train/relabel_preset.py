"""Renames the `lidarpose.preset` metadata of a shipped model (the graph and weights are
untouched, so its goldens stay valid) and updates its SHA-256 in golden/manifest.json.

Used once, when the `flight` preset changed to the 2 x 2-cell correlation layer: the drone
models, trained with the first design, were relabelled `flight-r4` and `cnn-only-r4`.

    .venv/bin/python relabel_preset.py ../flight_drone.onnx flight-r4
"""
import argparse
import hashlib
import json
from pathlib import Path

import onnx


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("model", type=Path)
    ap.add_argument("preset")
    ap.add_argument("--manifest", type=Path, default=Path("../golden/manifest.json"))
    a = ap.parse_args()
    m = onnx.load(str(a.model))
    entry = next(p for p in m.metadata_props if p.key == "lidarpose.preset")
    print(f"{a.model.name}: preset {entry.value} -> {a.preset}")
    entry.value = a.preset
    onnx.save(m, str(a.model))
    manifest = json.loads(a.manifest.read_text())
    manifest["models"][a.model.name]["sha256"] = hashlib.sha256(a.model.read_bytes()).hexdigest()
    a.manifest.write_text(json.dumps(manifest, indent=1) + "\n")


if __name__ == "__main__":
    main()
