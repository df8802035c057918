"""Parameters and multiply-accumulates per frame (one single-step call) of each preset's
graph at a projection's plane size, counted from the layers' shapes (Conv2d, Linear, LSTM).

Since model contract 2 the direct alignment runs in lidarpose-core before the graph (its
features are the `align` input), so it is not in the count; for the alignment presets the
line also gives what its matrix products cost inside the contract-1 graph (the two banded
warps of the map and of its mask and the 6 × 6 normal equations per step), the figure that
the earlier model card counted in. The core's stage is timed, not counted
(capi/examples/profile_ops.rs).

    .venv/bin/python macs.py --plane 64x64 --preset flight
"""
import argparse

import torch
from torch import nn

from presets import ALIGN_FEATURES, PRESETS, PoseNet, count

UNKNOWNS = 6  # the alignment's Gauss–Newton unknowns: δ_r, δ_c, c, α, β, γ


def macs(model, image):
    total = []

    def conv(m, i, o):
        total.append(o.numel() * m.in_channels // m.groups * m.kernel_size[0] * m.kernel_size[1])

    def linear(m, i, o):
        total.append(m.in_features * m.out_features)

    def lstm(m, i, o):
        for layer in range(m.num_layers):
            inp = m.input_size if layer == 0 else m.hidden_size
            total.append(4 * m.hidden_size * (inp + m.hidden_size))

    for mod in model.modules():
        if isinstance(mod, nn.Conv2d):
            mod.register_forward_hook(conv)
        elif isinstance(mod, nn.Linear):
            mod.register_forward_hook(linear)
        elif isinstance(mod, nn.LSTM):
            mod.register_forward_hook(lstm)
    args = [image]
    if model.takes_align:
        args.append(torch.zeros(1, ALIGN_FEATURES))
    if model.lstm is not None:
        z = torch.zeros(model.preset.lstm_layers, 1, model.preset.lstm_hidden)
        args += [z, z]
    with torch.no_grad():
        model(*args)
    return sum(total)


def contract1_align_macs(levels, plane_h, plane_w):
    """The alignment's matrix products per pair as the contract-1 graph ran them (align.py):
    per step, two warps W_r · a · W_cᵀ of the map and its mask, and the normal equations."""
    total = 0
    for p, steps in levels:
        h, w = plane_h // p, plane_w // p
        n = (h - 2) * (w - 2)
        total += steps * (2 * (h * h * w + h * w * w) + UNKNOWNS * UNKNOWNS * n + UNKNOWNS * n)
    return total


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--plane", default="128x32", help="HxW of one plane")
    ap.add_argument("--preset", nargs="+", default=sorted(PRESETS))
    a = ap.parse_args()
    h, w = (int(v) for v in a.plane.split("x"))
    torch.set_num_threads(1)
    for name in a.preset:
        model = PoseNet(PRESETS[name], h, w, [0.0] * 12, [1.0] * 12).eval()
        line = f"{name} at {h}x{w} planes: {count(model):,} parameters, {macs(model, torch.zeros(1, 1, 6 * h, w)) / 1e6:.1f} M MACs per frame"
        if model.takes_align:
            line += (f" in the graph; the direct alignment runs in lidarpose-core before it (in the contract-1 graph "
                     f"its products were {contract1_align_macs(model.preset.align, h, w) / 1e6:.1f} M more)")
        print(line)


if __name__ == "__main__":
    main()
