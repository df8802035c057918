"""The PyTorch prototype of the direct alignment of the boresight plane pair (XY for the flash,
YZ for the drone's VLP-16), the flight presets' first stage (issue #4).

Since model contract 2 (issue #18) the stage runs in lidarpose-core (`core/src/align/`), before
the graph, and the dataset exports its features (`tensors/align.npy`): training, evaluation,
export and the goldens read those and never import this module. It is kept for one use only,
`diagnose.py --readout` on the pairs and planes that the dataset does not export (planes
other than the boresight, pairs `--stride` sweeps apart), and as the description of what the
contract-1 graphs computed (the shipped models were trained on it; split_alignment.py).

The boresight plane of a pair is two depth maps of the same ground. A lateral translation shifts
the map, a boresight translation offsets its depth, a rotation about a lateral axis shifts
it *and* tilts its depth by a ramp (z' ≈ z ± θ·y, the only cue that tells that rotation from
the lateral translation, measured in results/earlier-design.md), and a
rotation about the boresight turns it. This layer fits those effects by Gauss–Newton on
the depth difference (a Lucas–Kanade alignment, Baker & Matthews 2004):

    n(p) ≈ a(p − u − δ) + c + α·X + β·Y        (+ the boresight turn γ, linearized)

with u the accumulated shift of the older map in pixels, (c, α, β) the depth offset and
ramps, X, Y the centred pixel coordinates. It runs coarse to fine from u = 0 over `levels`
((cell size, steps); the flash's default is one step on 4 × 4-pixel cells, one on 2 × 2 and
two at full resolution), so a shift of several pixels is first met where it is under a cell.
(Starting instead from the best whole-cell shift of a search, as `PairCorrelation` does, was
worse on validation and cost more; more steps per level gained nothing.) The gradient is the
mean of both maps' (efficient second-order minimization).

The older map is warped by bilinear interpolation written as two banded matrix products,
W_r(u_r) · a · W_c(u_c)ᵀ with W(u)[i, j] = max(0, 1 − |i − j − u|), so the graph exports to
plain ONNX (MatMul, Abs, Relu) that tract runs; the interpolation is normalized by the warped
mask, and every pixel weight is continuous in the shift. The 6 × 6 normal equations are
summed and solved in f64 by an unrolled Gauss–Jordan elimination with Jacobi scaling and a
small ridge; each step is clipped to ±2 cells of its level. The layer has no weights.

Its outputs per pair, `FEATURES` of them: u_r, u_c (full-resolution pixels), c, α, β, γ, the
rms residual of the last fit, the fraction of pixels used and the rms residual of the first
(coarsest) fit. On the lunar validation split a *linear* readout of the first six (fitted on
the training split, 7 coefficients per motion component) predicts the rotation about x, y, z
with R² 0.98 / 0.99 / 0.77 and the translation with 0.90 / 0.99 / 1.00; the learned layers
correct it.
"""
import torch
import torch.nn.functional as F
from torch import nn

FEATURES = 9
UNKNOWNS = 6  # δ_r, δ_c, c, α, β, γ


def masked_pool(v, m, p):
    """The masked mean of each p × p cell and its mask (a cell has a return if any pixel has)."""
    if p == 1:
        return v, m
    cm = F.avg_pool2d(m.unsqueeze(1), p)[:, 0]
    return F.avg_pool2d((v * m).unsqueeze(1), p)[:, 0] / cm.clamp(min=1.0 / (p * p)), (cm > 0).float()


def warp_matrix(u, n):
    """[B, n, n] bilinear interpolation matrix that shifts a length-n axis by u (per batch):
    out[i] = Σ_j max(0, 1 − |i − u − j|) · in[j], so out(p) = in(p − u)."""
    i = torch.arange(n, dtype=torch.float32)
    diff = i.view(1, n, 1) - i.view(1, 1, n) - u.view(-1, 1, 1)
    return F.relu(1.0 - diff.abs())


def solve(a, b, ridge=1e-4):
    """Solve a [B, k, k] symmetric positive semi-definite system by Gauss–Jordan elimination,
    unrolled (static indices only). Jacobi scaling first; `ridge` (relative to the scaled unit
    diagonal) keeps an unobservable unknown at 0 instead of dividing by zero."""
    k = a.shape[-1]
    eye = torch.eye(k, dtype=a.dtype)
    s = torch.rsqrt((a * eye).sum(dim=2) + 1e-20)  # [B, k], 1/√diag
    m = a * s.unsqueeze(2) * s.unsqueeze(1) + ridge * eye
    aug = torch.cat([m, (b * s).unsqueeze(2)], dim=2)  # [B, k, k+1]
    for j in range(k):
        e = eye[j].view(1, k, 1)
        row = aug[:, j : j + 1, :] / aug[:, j : j + 1, j : j + 1]
        aug = (aug - aug[:, :, j : j + 1] * (1.0 - e) * row) * (1.0 - e) + e * row
    return aug[:, :, k] * s


class DirectAlignment(nn.Module):
    def __init__(self, plane_h, plane_w, levels=((4, 1), (2, 1), (1, 2)), plane=0):
        super().__init__()
        self.plane = plane
        for p, _ in levels:
            if plane_h % p or plane_w % p:
                raise ValueError(f"planes {plane_h}x{plane_w} do not divide into {p}x{p} cells")
        self.levels = levels

    def step(self, a, ma, n, mn, u, p):
        """One Gauss–Newton step at the level pooled by p; returns the new shift and the fit."""
        a, ma = masked_pool(a, ma, p)
        n, mn = masked_pool(n, mn, p)
        h, w = a.shape[1:]
        wr, wc = warp_matrix(u[:, 0] / p, h), warp_matrix(u[:, 1] / p, w)
        # The warp interpolates over the older map's returns only (normalized by the warped
        # mask), and a pixel's weight falls from 1 to 0 as the part of its footprint without
        # returns grows from 0 to 10 %. Every weight is a continuous function of the shift, so
        # the two runtimes' rounding differences cannot flip a pixel in or out of the fit (a
        # hard threshold did, and moved the pose by 1e-6 between tract and onnxruntime).
        # The map and its mask go through the same two products, stacked (fewer, larger
        # products run faster in tract).
        both = wr.unsqueeze(1) @ torch.stack([a, ma], dim=1) @ wc.transpose(1, 2).unsqueeze(1)
        aw, mw = both[:, 0], both[:, 1]
        aw = aw / mw.clamp(min=1e-3)
        mw = ((mw - 0.9) * 10.0).clamp(0.0, 1.0)
        # Central differences on the interior; a pixel counts where it and its four
        # neighbours have warped returns and the newer map has one.
        ok = mw[:, 1:-1, 1:-1] * mw[:, 2:, 1:-1] * mw[:, :-2, 1:-1] * mw[:, 1:-1, 2:] * mw[:, 1:-1, :-2]
        ok = ok * mn[:, 1:-1, 1:-1]
        # The gradient is the mean of both maps' (efficient second-order minimization, Benhimane
        # & Malis 2004): the linearization then holds over a wider shift and is not biased
        # towards the older map's pixel grid.
        ok = ok * mn[:, 2:, 1:-1] * mn[:, :-2, 1:-1] * mn[:, 1:-1, 2:] * mn[:, 1:-1, :-2]
        gx = (aw[:, 2:, 1:-1] - aw[:, :-2, 1:-1] + n[:, 2:, 1:-1] - n[:, :-2, 1:-1]) * 0.25 / p
        gy = (aw[:, 1:-1, 2:] - aw[:, 1:-1, :-2] + n[:, 1:-1, 2:] - n[:, 1:-1, :-2]) * 0.25 / p
        d = n[:, 1:-1, 1:-1] - aw[:, 1:-1, 1:-1]
        rows = (torch.arange(1, h - 1, dtype=torch.float32) + 0.5 - h / 2) * p
        cols = (torch.arange(1, w - 1, dtype=torch.float32) + 0.5 - w / 2) * p
        x = rows.view(1, -1, 1).expand_as(d)
        y = cols.view(1, 1, -1).expand_as(d)
        one = torch.ones_like(d)
        j = torch.stack([-gx, -gy, one, x / (h * p), y / (w * p), gx * y - gy * x], dim=1)
        b_ = d.shape[0]
        # The normal equations are summed and solved in f64: the boresight turn is the least
        # determined unknown, and in f32 the two runtimes' summation orders moved the pose by
        # 1e-6 and the trained LSTM's state by 2e-4 (the golden check failed). tract runs the
        # f64 products on its generic kernels, which a static link must keep
        # (keep_generic_kernels in core/src/engine/model.rs).
        jm = (j * ok.unsqueeze(1)).reshape(b_, UNKNOWNS, -1).double()
        jf = j.reshape(b_, UNKNOWNS, -1).double()
        df = d.reshape(b_, -1, 1).double()
        a_ = jm @ jf.transpose(1, 2)
        rhs = (jm @ df)[:, :, 0]
        sol = solve(a_, rhs).float()
        count = ok.sum(dim=(1, 2))
        resid = ((d - (j * sol.view(b_, UNKNOWNS, 1, 1)).sum(dim=1)) ** 2 * ok).sum(dim=(1, 2))
        rms = torch.sqrt(resid / count.clamp(min=1.0) + 1e-12)
        delta = sol[:, :2].clamp(-2.0 * p, 2.0 * p)
        return u + delta, sol, rms, count / ((h - 2) * (w - 2))

    def forward(self, older, newer):
        """older, newer: [B, 3, H, W] projected frames (XY, XZ, YZ) -> [B, FEATURES]."""
        a, n = older[:, self.plane], newer[:, self.plane]
        ma, mn = (a > 0).float(), (n > 0).float()
        u, first = torch.zeros(a.shape[0], 2), None
        for p, iterations in self.levels:
            for _ in range(iterations):
                u, sol, rms, frac = self.step(a, ma, n, mn, u, p)
                first = rms if first is None else first
        # The last step's shift update is in u; its depth offset, ramps and turn are the fit.
        return torch.cat([u, sol[:, 2:], rms.unsqueeze(1), frac.unsqueeze(1), first.unsqueeze(1)], dim=1)
