"""Network presets (one code path): `paper` (Table 3 exactly), `cnn-only` (Table 5's
comparison) and `flight` (the shipped default); `flight-c2`/`flight-r4` and their CNN-only
twins are the earlier designs, kept so that their runs and models stay loadable.

Every preset maps the model contract's input `image` [B, 1, 6H, W] (the pair I_{k-1,k},
I_{k-1} above I_k, eq. 6 and §3.4) to the 12 values of eq. 3, `[r11 r21 r31 r12 r22 r32
r13 r23 r33 t1 t2 t3]`, carrying LSTM state (h, c) [layers, B, hidden] where it has one.
The presets with a direct alignment also take its nine raw features, `align` [B, 9]
(contract 2): the alignment itself runs in lidarpose-core (`core/src/align/`), and the
dataset exports its features per pair (`tensors/align.npy`), so the network never computes
them.
"""
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

import contract
from contract import ALIGN_FEATURES, boresight_plane  # noqa: F401 (boresight_plane: re-exported)


@dataclass(frozen=True)
class Preset:
    name: str
    # Conv stack: (out_channels, kernel, stride, padding) per layer.
    convs: tuple
    fc: int
    lstm_layers: int
    lstm_hidden: int
    head: int  # width of the final FC; its first 12 outputs are the pose (Table 3: 1024)
    two_channel: bool  # take the pair as two channels (flight) or stacked (paper)
    batch_norm: bool = False  # BatchNorm after each conv (folded into the conv at export)
    # Flight: a third input channel, the masked difference (I_k − I_{k-1}) where both frames
    # have a return; and per-plane global average pools of every conv block's output fed to
    # FC1 beside the flattened map. A mean depth change over a plane is what the boresight
    # translation is (on validation the masked mean difference of the XY plane alone
    # correlates with t_z/s at −0.990), and a strided conv stack with a flatten cannot form
    # such a precise global mean.
    pooled_skips: bool = False
    # A correlation layer (flight): for each plane and each shift within ±`correlation`
    # pixels, statistics of the newer frame against the shifted older one (PairCorrelation),
    # batch-normalized and fed to FC1. Zero: none.
    correlation: int = 0
    # The correlation layer's cell size in pixels (1: full resolution).
    correlation_pool: int = 1
    # The direct alignment of the boresight plane pair (lidarpose-core's `align` stage, the
    # `align` input of contract 2): its features go into FC1 and, through a linear layer,
    # straight onto the head's output, so the learned layers correct a geometric estimate
    # instead of forming one. Empty: none; otherwise its pyramid, (cell size, Gauss–Newton
    # steps) per level (exported as `lidarpose.align_levels`; the dataset's features must
    # have been made with the same).
    align: tuple = ()


FLIGHT_CONVS = ((16, 3, 1, 1), (32, 3, 2, 1), (48, 3, 2, 1), (64, 3, 2, 1), (64, 3, 2, 1))
ALIGNED_CONVS = ((16, 3, 2, 1), (32, 3, 2, 1), (48, 3, 2, 1), (64, 3, 2, 1))
ALIGN_LEVELS = ((4, 1), (2, 1), (1, 2))
SPARSE_LEVELS = ((4, 1), (2, 2))

PRESETS = {
    # Table 3: 768x32 input; conv 5x5 s2 64/128/256 pad 3/2/2; FC 1024; LSTM 3x1000; FC 1024.
    "paper": Preset("paper", ((64, 5, 2, 3), (128, 5, 2, 2), (256, 5, 2, 2)), 1024, 3, 1000, 1024, False),
    # Table 5's CNN-only on the paper's CNN: the same CNN and FC, regression straight from FC1.
    "paper-cnn-only": Preset("paper-cnn-only", ((64, 5, 2, 3), (128, 5, 2, 2), (256, 5, 2, 2)), 1024, 0, 0, 12, False),
    # Flight: the two frames as channels, so every convolution sees the same spot of both;
    # a deeper, narrower stack (batch-normalized); an FC bridge; two stacked LSTMs; the head;
    # and the direct alignment of the boresight (XY) pair feeding FC1 and the output. It replaces the
    # correlation layer, and the conv stack is strided from its first layer (8.8 M MACs
    # against 38 M), which pays for the alignment's time (in tract then, in lidarpose-core now).
    "flight": Preset("flight", ALIGNED_CONVS, 256, 2, 192, 12, True, True, True, align=ALIGN_LEVELS),
    # The shipped CNN-only comparison (Table 5's ablation on the flight network): the same
    # CNN, alignment and FC bridge, the LSTMs replaced by one FC layer of the same width.
    "cnn-only": Preset("cnn-only", ALIGNED_CONVS, 256, 0, 192, 12, True, True, True, align=ALIGN_LEVELS),
    # The same for the drone's VLP-16, whose boresight plane holds one column per ring with
    # gaps between them: the alignment stops at 2 × 2-pixel cells, which bridge the gaps (on
    # drone validation, full-resolution steps made the linear readout fail).
    "flight-sparse": Preset("flight-sparse", ALIGNED_CONVS, 256, 2, 192, 12, True, True, True, align=SPARSE_LEVELS),
    "cnn-only-sparse": Preset("cnn-only-sparse", ALIGNED_CONVS, 256, 0, 192, 12, True, True, True, align=SPARSE_LEVELS),
    # The paper's PANGU modality (§3.1–3.2, Table 4; issue #21): the flash LiDAR's range,
    # slope and elevation images instead of depth projections (`lidarpose dataset
    # --modality rse`, made by lidarpose-core's `projection::rse`). `paper-rse` is the paper
    # preset's network on the paper's 768 x 64 pair input (128 x 64 images,
    # `--plane-h 128 --plane-w 64`); `flight-rse` is the flight network on 64 x 64 images,
    # its direct alignment on the range image (plane 0), whose mean change over the frame
    # is the boresight translation as the XY depth plane's is.
    "paper-rse": Preset("paper-rse", ((64, 5, 2, 3), (128, 5, 2, 2), (256, 5, 2, 2)), 1024, 3, 1000, 1024, False),
    "flight-rse": Preset("flight-rse", ALIGNED_CONVS, 256, 2, 192, 12, True, True, True, align=ALIGN_LEVELS),
    # The second design (shipped for the lunar scenario until the alignment layer): the
    # correlation layer on 2 × 2-pixel cells within ±2 cells (±4 pixels). At full resolution
    # its 81 shifts cost as much in tract as the whole conv stack (about 3 ms of a 5.6 ms
    # frame), above the 4 ms budget; see models/MODEL_CARD.md.
    "flight-c2": Preset("flight-c2", FLIGHT_CONVS, 256, 2, 192, 12, True, True, True, 2, 2),
    "cnn-only-c2": Preset("cnn-only-c2", FLIGHT_CONVS, 256, 0, 192, 12, True, True, True, 2, 2),
    # The first flight design (the shipped drone models): the correlation layer at full
    # resolution within ±4 pixels.
    "flight-r4": Preset("flight-r4", FLIGHT_CONVS, 256, 2, 192, 12, True, True, True, 4),
    "cnn-only-r4": Preset("cnn-only-r4", FLIGHT_CONVS, 256, 0, 192, 12, True, True, True, 4),
}


class PairCorrelation(nn.Module):
    """A correlation layer over the pair: for each of the three planes and each shift
    (dy, dx) in [-r, r]², over the pixels where both frames have a return, the mean and the
    variance of I_k(p) − I_{k-1}(p − (dy, dx)). The variance is smallest at the shift that
    best aligns the frames (the lateral motion, in pixels), the mean at that shift is the
    depth change along the plane's depth axis.

    With `pool` > 1 the planes are first reduced to pool × pool cells (the masked mean of
    each cell's returns; a cell has a return if any pixel has one), so r cells cover
    r · pool pixels.

    Per shift only three sums are needed, and they expand into products of the two frames
    (m = mn · ma' is binary, so m² = m):
        count = Σ mn ma',   Σd = Σ mn n ma' − Σ mn ma' a',
        Σd² = Σ mn n² ma' − 2 Σ mn n ma' a' + Σ mn ma' a'²,
    where ' marks the older frame shifted by (dy, dx). The six products are one multiply of
    two six-channel stacks and one reduction per shift, so the exported graph has four nodes
    per shift (two static slices, Mul, ReduceSum) instead of about sixteen."""

    def __init__(self, plane_h: int, plane_w: int, radius: int, pool: int = 1):
        super().__init__()
        if plane_h % pool or plane_w % pool:
            raise ValueError(f"planes {plane_h}x{plane_w} do not divide into {pool}x{pool} cells")
        self.h, self.w, self.r, self.pool = plane_h // pool, plane_w // pool, radius, pool
        self.features = 3 * 2 * (2 * radius + 1) ** 2

    def forward(self, older, newer):
        b, h, w, p = older.shape[0], self.h, self.w, self.pool
        a, n = older.reshape(b, 3, h * p, w * p), newer.reshape(b, 3, h * p, w * p)
        ma, mn = (a > 0).float(), (n > 0).float()
        if p > 1:
            ca, cn = F.avg_pool2d(ma, p), F.avg_pool2d(mn, p)
            a = F.avg_pool2d(a, p) / ca.clamp(min=1.0 / (p * p))
            n = F.avg_pool2d(n, p) / cn.clamp(min=1.0 / (p * p))
            ma, mn = (ca > 0).float(), (cn > 0).float()
        # Six channels per plane: [count, Σ n, Σ a', Σ n², Σ n a', Σ a'²] terms.
        left = torch.cat([mn, mn * n, mn, mn * n * n, mn * n, mn], dim=1)
        right = torch.cat([ma, ma, ma * a, ma, ma * a, ma * a * a], dim=1)
        sums = []
        for dy in range(-self.r, self.r + 1):
            for dx in range(-self.r, self.r + 1):
                yn, ya = slice(max(dy, 0), h + min(dy, 0)), slice(max(-dy, 0), h + min(-dy, 0))
                xn, xa = slice(max(dx, 0), w + min(dx, 0)), slice(max(-dx, 0), w + min(-dx, 0))
                sums.append((left[:, :, yn, xn] * right[:, :, ya, xa]).sum(dim=(2, 3)))
        s = torch.stack(sums, dim=1).reshape(b, len(sums), 6, 3)  # [B, shifts, term, plane]
        count = s[:, :, 0].clamp(min=1.0)
        mean = (s[:, :, 1] - s[:, :, 2]) / count
        var = (s[:, :, 3] - 2.0 * s[:, :, 4] + s[:, :, 5]) / count - mean * mean
        # Feature order of the shipped models: per shift, (mean, var), each over the planes.
        return torch.stack([mean, var], dim=2).reshape(b, -1)


class PoseNet(nn.Module):
    """CNN (+ LSTM) of a preset. `forward(image[, align][, h, c])` takes a batch of single
    steps (the contract's inputs in order); `sequence(images, align, state)` runs
    [B, T, 1, 6H, W] (and the features [B, T, 9]) for training."""

    def __init__(self, preset: Preset, plane_h: int, plane_w: int, target_mean, target_std):
        super().__init__()
        self.preset = preset
        self.plane_h, self.plane_w = plane_h, plane_w
        c_in = (3 if preset.pooled_skips else 2) if preset.two_channel else 1
        blocks, h, w = [], (3 * plane_h if preset.two_channel else 6 * plane_h), plane_w
        for out, k, s, p in preset.convs:
            layers = [nn.Conv2d(c_in, out, k, s, p, bias=not preset.batch_norm)]
            if preset.batch_norm:
                layers.append(nn.BatchNorm2d(out))
            layers.append(nn.ReLU(inplace=True))
            blocks.append(nn.Sequential(*layers))
            c_in = out
            h, w = (h + 2 * p - k) // s + 1, (w + 2 * p - k) // s + 1
            if preset.pooled_skips and h % 3:
                raise ValueError(f"pooled skips need each block's height divisible by 3 planes (got {h})")
        self.cnn = nn.ModuleList(blocks)
        skips = 3 * sum(c[0] for c in preset.convs) if preset.pooled_skips else 0
        if preset.correlation and not preset.two_channel:
            raise ValueError("the correlation layer needs the pair as channels")
        if preset.correlation:
            self.corr = PairCorrelation(plane_h, plane_w, preset.correlation, preset.correlation_pool)
            self.corr_norm = nn.BatchNorm1d(self.corr.features)
            skips += self.corr.features
        else:
            self.corr = None
        self.takes_align = bool(preset.align)
        for p, _ in preset.align:
            if plane_h % p or plane_w % p:
                raise ValueError(f"planes {plane_h}x{plane_w} do not divide into the alignment's {p}x{p} cells")
        if preset.align:
            # A fixed standardization of the features (set from the training split by
            # train.init_readout, with the least-squares readout `align_out`).
            self.register_buffer("align_mean", torch.zeros(ALIGN_FEATURES))
            self.register_buffer("align_std", torch.ones(ALIGN_FEATURES))
            self.align_out = nn.Linear(ALIGN_FEATURES, 12)
            skips += ALIGN_FEATURES
        self.fc1 = nn.Sequential(nn.Linear(c_in * h * w + skips, preset.fc), nn.ReLU(inplace=True))
        if preset.lstm_layers:
            self.lstm = nn.LSTM(preset.fc, preset.lstm_hidden, preset.lstm_layers, batch_first=True)
            self.head = nn.Linear(preset.lstm_hidden, preset.head)
        elif preset.lstm_hidden:
            # CNN-only with an FC layer in the LSTMs' place.
            self.lstm = None
            self.head = nn.Sequential(nn.Linear(preset.fc, preset.lstm_hidden), nn.ReLU(inplace=True),
                                      nn.Linear(preset.lstm_hidden, preset.head))
        else:
            self.lstm = None
            self.head = nn.Linear(preset.fc, preset.head)
        # The network regresses normalized targets; the exported graph de-normalizes, so the
        # ONNX output is the raw eq. 3 vector.
        self.register_buffer("target_mean", torch.as_tensor(target_mean, dtype=torch.float32))
        self.register_buffer("target_std", torch.as_tensor(target_std, dtype=torch.float32))

    def features(self, image, align=None):
        """image [B, 1, 6H, W] and, for an alignment preset, its raw features [B, 9] -> FC1's
        output and the readout of the alignment (None without one)."""
        b = image.shape[0]
        if self.takes_align != (align is not None):
            raise ValueError(f"preset {self.preset.name} " + ("takes" if self.takes_align else "has no")
                             + " alignment features (align)")
        if self.preset.two_channel:
            older, newer = self.pair(image)
            if self.preset.pooled_skips:
                both = (older > 0).float() * (newer > 0).float()
                image = torch.cat([older, newer, (newer - older) * both], dim=1)
            else:
                image = torch.cat([older, newer], dim=1)
        x, pooled, direct = image, [], None
        if self.corr is not None:
            pooled.append(self.corr_norm(self.corr(older, newer)))
        if self.takes_align:
            # Standardized and clipped, so that a pair the alignment could not fit cannot
            # blow up the layers after it.
            a = self.standardized(align)
            pooled.append(a)
            direct = self.align_out(a)
        for block in self.cnn:
            x = block(x)
            if self.preset.pooled_skips:
                # Per-plane means: the map's three vertical thirds are XY, XZ, YZ.
                c, hh, ww = x.shape[1:]
                pooled.append(x.reshape(b, c, 3, (hh // 3) * ww).mean(dim=3).reshape(b, 3 * c))
        return self.fc1(torch.cat([x.reshape(b, -1)] + pooled, dim=1)), direct

    def pair(self, image):
        """image [B, 1, 6H, W] -> I_{k-1}, I_k, each [B, 1, 3H, W]."""
        return image.reshape(image.shape[0], 2, 3 * self.plane_h, self.plane_w).split(1, dim=1)

    def standardized(self, align):
        """The raw alignment features [..., 9] standardized and clipped to ±8."""
        return ((align - self.align_mean) / self.align_std).clamp(-8.0, 8.0)

    def normalized(self, out, direct=None):
        out = out[..., :12]
        return out if direct is None else out + direct

    def denormalize(self, y):
        return y * self.target_std + self.target_mean

    def sequence(self, images, align=None, state=None):
        """images [B, T, 1, 6H, W] and raw alignment features [B, T, 9] (alignment presets;
        None otherwise) -> normalized outputs [B, T, 12], new state."""
        b, t = images.shape[:2]
        flat = None if align is None else align.reshape(b * t, align.shape[-1])
        f, direct = self.features(images.reshape(b * t, *images.shape[2:]), flat)
        f = f.reshape(b, t, -1)
        direct = None if direct is None else direct.reshape(b, t, 12)
        if self.lstm is not None:
            f, state = self.lstm(f, state)
        return self.normalized(self.head(f), direct), state

    def forward(self, image, *inputs):
        """One step, as exported, the contract's inputs in order: image [B,1,6H,W], align
        [B,9] (alignment presets), h/c [layers,B,hidden] (LSTM presets) -> pose [B,12], h1, c1."""
        if self.takes_align and not inputs:
            raise ValueError(f"preset {self.preset.name} takes alignment features (align) after the image")
        align, state = (inputs[0], inputs[1:]) if self.takes_align else (None, inputs)
        f, direct = self.features(image, align)
        if self.lstm is None:
            if state:
                raise ValueError(f"preset {self.preset.name} has no LSTM state")
            return self.denormalize(self.normalized(self.head(f), direct))
        y, (h1, c1) = self.lstm(f.unsqueeze(1), tuple(state) if state else None)  # no state: zero
        return self.denormalize(self.normalized(self.head(y[:, 0]), direct)), h1, c1


def modality(preset_name):
    """The input modality a preset is trained on: `rse` for the `-rse` presets, else `depth`."""
    return "rse" if preset_name.endswith("-rse") else "depth"


def build(preset_name, projection, mean, std):
    """The network of a preset for a projection (as train.py, export.py and evaluate.py make
    it); a projection of another modality than the preset's is refused."""
    made = projection.get("modality", "depth")
    if made != modality(preset_name):
        raise ValueError(f"preset {preset_name} reads {modality(preset_name)} images; the dataset holds {made}")
    return PoseNet(PRESETS[preset_name], projection["plane_h"], projection["plane_w"], mean, std)


def align_levels(preset):
    """`lidarpose.align_levels` of a preset: "cell x steps" per level, coarse to fine."""
    return contract.align_levels(preset.align)


def count(model):
    return sum(p.numel() for p in model.parameters())
