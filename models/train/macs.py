"""Parameters and multiply-accumulates per frame (one single-step call) of each preset at a
projection's plane size, counted from the layers' shapes (Conv2d, Linear, LSTM, and the direct alignment's matrix
products).

    .venv/bin/python macs.py --plane 64x64 --preset flight
"""
import argparse

import torch
from torch import nn

from presets import PRESETS, PoseNet, count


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
    with torch.no_grad():
        if model.lstm is not None:
            z = torch.zeros(model.preset.lstm_layers, 1, model.preset.lstm_hidden)
            model(image, z, z)
        else:
            model(image)
    if model.align is not None:
        total.append(model.align.macs(model.plane_h, model.plane_w))
    return sum(total)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--plane", default="128x32", help="HxW of one plane")
    ap.add_argument("--preset", nargs="+", default=sorted(PRESETS))
    a = ap.parse_args()
    h, w = (int(v) for v in a.plane.split("x"))
    torch.set_num_threads(1)
    for name in a.preset:
        model = PoseNet(PRESETS[name], h, w, [0.0] * 12, [1.0] * 12).eval()
        print(f"{name} at {h}x{w} planes: {count(model):,} parameters, {macs(model, torch.zeros(1, 1, 6 * h, w)) / 1e6:.1f} M MACs per frame")


if __name__ == "__main__":
    main()
