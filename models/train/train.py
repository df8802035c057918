"""Train a preset on the simulator's dataset with truncated BPTT over whole sequences,
early stopping on the validation split, then export ONNX (see export.py).

    .venv/bin/python train.py --data ../../out/dataset --scenario lunar-descent \
        --preset flight --out runs/flight-lunar

Writes runs/<name>/: best.pt, history.json, loss.png, val_metrics.json.

The alignment presets read each pair's direct-alignment features from the dataset
(`tensors/align.npy`, made by lidarpose-core's `align` stage, as in flight).
"""
import argparse
import json
import math
import random
import time
from pathlib import Path

import numpy as np
import torch

import data
import metrics
from presets import PRESETS, build, count


class Streams:
    """Truncated BPTT over whole sequences with decorrelated batches: `batch` streams, each
    walking one sequence chunk by chunk with its LSTM state carried across chunks (state
    from zero at the sequence's first frame). A stream that ends takes a new random
    sequence. Streams start at random phases, so a batch mixes altitudes instead of sweeping
    every sequence from 1200 m down in lockstep (which drags the model along the descent)."""

    def __init__(self, seqs, batch, rng):
        self.seqs, self.rng = seqs, rng
        self.cur = [rng.randrange(len(seqs)) for _ in range(batch)]
        self.pos = [rng.randrange(len(seqs[c].targets)) // 2 for c in self.cur]
        self.fresh = [True] * batch
        self.state = None

    def next_chunk(self, length, inputs_t):
        """The next chunk of every stream: images [B, T, 1, 6H, W], alignment features
        [B, T, 9] (None without), targets [B, T, 12], mask [B, T] and the carried state."""
        b = len(self.cur)
        for i in range(b):
            if self.pos[i] >= len(self.seqs[self.cur[i]].targets):
                self.cur[i], self.pos[i], self.fresh[i] = self.rng.randrange(len(self.seqs)), 0, True
        shape = self.seqs[0].images.shape[1:]
        x, y, m = torch.zeros((b, length, *shape)), torch.zeros((b, length, 12)), torch.zeros((b, length))
        a = None if self.seqs[0].align is None else torch.zeros((b, length, self.seqs[0].align.shape[1]))
        for i in range(b):
            s, t0 = self.seqs[self.cur[i]], self.pos[i]
            k = min(length, len(s.targets) - t0)
            images, align = inputs_t[s.name]
            x[i, :k] = images[t0 : t0 + k]
            if a is not None:
                a[i, :k] = align[t0 : t0 + k]
            y[i, :k] = torch.from_numpy(s.targets[t0 : t0 + k])
            m[i, :k] = 1.0
            self.pos[i] += length
        state = self.state
        if state is not None:
            keep = torch.tensor([0.0 if f else 1.0 for f in self.fresh]).view(1, b, 1)
            state = tuple(t * keep for t in state)
        self.fresh = [False] * b
        return x, a, y, m, state

    def keep(self, state):
        self.state = None if state is None else tuple(t.detach() for t in state)


def target_normalization(targets):
    """Per-value mean and std of the 12 eq. 3 targets, except that the nine rotation entries
    share one std (that of the off-diagonal entries): the diagonal entries, 1 − θ²/2, vary
    by ~1e-5, and normalizing them by their own std would make the loss chase noise in
    values that carry almost no information."""
    mean, std = targets.mean(axis=0), targets.std(axis=0) + 1e-6
    std[:9] = std[[1, 2, 3, 5, 6, 7]].mean()
    return mean, std


def pose_loss(out, target, mask, t_weight):
    """Loss on the 12 normalized eq. 3 values: the mean squared error of the nine rotation
    entries and that of the three translation entries, the latter weighted by `t_weight`.
    (A plain mean over the 12 let the frame-to-frame attitude jitter, which the network
    can barely see, make 75 % of the loss: on the training split the first runs left the
    translation underfit at 17 % error, while one image statistic correlates with t_z/s at −0.990:
    see diagnose.py.)"""
    se = (out - target) ** 2
    per = se[..., :9].mean(dim=-1) + t_weight * se[..., 9:].mean(dim=-1)
    return (per * mask).sum() / mask.sum().clamp(min=1.0)


def inputs(seqs):
    """Per sequence name, its images and alignment features (None if not loaded) as tensors."""
    return {s.name: (torch.from_numpy(np.ascontiguousarray(s.images)),
                     None if s.align is None else torch.from_numpy(np.ascontiguousarray(s.align)))
            for s in seqs}


def init_readout(model, seqs, mean, std):
    """Start the alignment presets from the alignment's linear readout: standardize its
    features (the dataset's align.npy) over the training split, fit `align_out` to the
    normalized targets by least squares, and zero the head's last layer, so that the first
    step's prediction is that readout and the learned layers train its correction (an
    untrained readout learns its O(1) weights at Adam's ~1e-3 per step: after 3 epochs the
    network was still at 10–12 % val T_error, where the readout alone is at 0.5 %)."""
    if any(s.align is None for s in seqs):
        raise ValueError("init_readout needs the sequences' alignment features (data.load(..., align=True))")
    with torch.no_grad():
        raw, ys = [], []
        for s in seqs:
            raw.append(torch.from_numpy(s.align))
            ys.append(torch.from_numpy((s.targets - mean) / std))
        raw, ys = torch.cat(raw), torch.cat(ys).float()
        model.align_mean.copy_(raw.mean(dim=0))
        model.align_std.copy_(raw.std(dim=0) + 1e-12)
        a = model.standardized(raw)
        x = torch.cat([a, torch.ones(len(a), 1)], dim=1).double()
        coef = torch.linalg.lstsq(x, ys.double()).solution.float()  # [F + 1, 12]
        model.align_out.weight.copy_(coef[:-1].T)
        model.align_out.bias.copy_(coef[-1])
        last = model.head if isinstance(model.head, torch.nn.Linear) else model.head[-1]
        last.weight.zero_()
        last.bias.zero_()
        resid = ((x.float() @ coef - ys) ** 2).mean(dim=0)
    print("linear readout of the alignment on the training split, normalized MSE per eq. 3 value: "
          + " ".join(f"{v:.3f}" for v in resid.tolist()), flush=True)


def run_sequence(model, s, inputs_t):
    """Predicted eq. 3 values (network units) over a whole sequence, state from zero."""
    images, align = inputs_t[s.name]
    with torch.no_grad():
        out, _ = model.sequence(images.unsqueeze(0), None if align is None else align.unsqueeze(0))
    return model.denormalize(out[0]).numpy()


def to_metres(pred, s, projection):
    pred = pred.copy()
    if projection["normalization"] == "range_scaled":
        pred[:, 9:] *= s.scales[:, None]
    return pred


def evaluate(model, seqs, inputs_t, projection, t_weight=2.0):
    model.eval()
    losses, errs = [], []
    for s in seqs:
        pred = run_sequence(model, s, inputs_t)
        norm = (pred - model.target_mean.numpy()) / model.target_std.numpy()
        tgt = (s.targets - model.target_mean.numpy()) / model.target_std.numpy()
        se = (norm - tgt) ** 2
        losses.append(float(se[:, :9].mean() + t_weight * se[:, 9:].mean()))
        errs.append(metrics.trajectory_errors(to_metres(pred, s, projection), s.targets_m))
    model.train()
    t_err = [e["t_error_pct"] for e in errs]
    return float(np.mean(losses)), errs, float(np.mean(t_err))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", type=Path, required=True)
    ap.add_argument("--scenario", default="lunar-descent")
    ap.add_argument("--preset", default="flight", choices=sorted(PRESETS))
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--epochs", type=int, default=40)
    ap.add_argument("--minutes", type=float, default=55.0, help="wall-clock budget")
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--seq-len", type=int, default=16)
    ap.add_argument("--lr", type=float, default=1e-3)
    ap.add_argument("--patience", type=int, default=8)
    ap.add_argument("--t-weight", type=float, default=2.0, help="translation against rotation in the loss")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--val-sequences", type=int, default=0, help="validate on the first N only (a short run)")
    ap.add_argument("--max-steps", type=int, default=0, help="stop after this many steps (a short run)")
    args = ap.parse_args()

    torch.manual_seed(args.seed)
    np.random.seed(args.seed)
    rng = random.Random(args.seed)
    torch.set_num_threads(args.threads)
    args.out.mkdir(parents=True, exist_ok=True)
    started = time.time()

    aligned = bool(PRESETS[args.preset].align)
    train, projection = data.load(args.data, "train", args.scenario, aligned)
    val, vproj = data.load(args.data, "val", args.scenario, aligned)
    if args.val_sequences:
        val = val[: args.val_sequences]
    if vproj != projection:
        raise ValueError("train and val were made with different projections")
    mean, std = target_normalization(np.concatenate([s.targets for s in train]))
    model = build(args.preset, projection, mean, std)
    print(f"{args.preset}: {count(model):,} parameters; {len(train)} train / {len(val)} val sequences; "
          f"{sum(len(s.targets) for s in train)} train pairs")
    inputs_t = inputs(train + val)
    if model.takes_align:
        init_readout(model, train, mean, std)
    opt = torch.optim.Adam(model.parameters(), lr=args.lr)
    mean_t, std_t = torch.from_numpy(mean), torch.from_numpy(std)
    history, best, bad = [], math.inf, 0
    steps = sum(len(s.targets) for s in train) // (args.batch * args.seq_len)
    streams = Streams(train, args.batch, rng)
    done_steps = 0
    for epoch in range(args.epochs):
        t_ep, total, n = time.time(), 0.0, 0
        for _ in range(steps):
            if (args.max_steps and done_steps >= args.max_steps) or (time.time() - started) / 60 > args.minutes:
                break
            # Cosine decay of the learning rate over the wall-clock budget, to lr/20.
            frac = min((time.time() - started) / 60 / args.minutes, 1.0)
            for g in opt.param_groups:
                g["lr"] = args.lr * (0.05 + 0.95 * 0.5 * (1 + math.cos(math.pi * frac)))
            x, a, y, m, state = streams.next_chunk(args.seq_len, inputs_t)
            out, state = model.sequence(x, a, state)
            streams.keep(state)
            yn = (y - mean_t) / std_t
            loss = pose_loss(out, yn, m, args.t_weight)
            opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
            opt.step()
            total, n, done_steps = total + float(loss.detach()), n + 1, done_steps + 1
        val_loss, errs, val_terr = evaluate(model, val, inputs_t, projection, args.t_weight)
        history.append({"epoch": epoch, "train_loss": total / max(n, 1), "val_loss": val_loss,
                        "val_t_error_pct": val_terr, "seconds": time.time() - t_ep,
                        "elapsed_min": (time.time() - started) / 60, "steps": done_steps})
        print(json.dumps(history[-1]), flush=True)
        if val_loss < best:
            best, bad = val_loss, 0
            torch.save({"state": model.state_dict(), "preset": args.preset, "projection": projection,
                        "mean": mean.tolist(), "std": std.tolist(), "epoch": epoch, "seed": args.seed}, args.out / "best.pt")
            (args.out / "val_metrics.json").write_text(json.dumps(errs, indent=1))
        else:
            bad += 1
        (args.out / "history.json").write_text(json.dumps(history, indent=1))
        plot(history, args.out / "loss.png")
        if bad >= args.patience or (time.time() - started) / 60 > args.minutes or (args.max_steps and done_steps >= args.max_steps):
            break
    print(f"done in {(time.time() - started) / 60:.1f} min, {done_steps} steps; best val loss {best:.4f}")


def plot(history, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(1, 2, figsize=(9, 3.2))
    e = [h["epoch"] for h in history]
    ax[0].semilogy(e, [h["train_loss"] for h in history], label="train")
    ax[0].semilogy(e, [h["val_loss"] for h in history], label="val")
    ax[0].set_xlabel("epoch"); ax[0].set_ylabel("normalized MSE"); ax[0].legend()
    ax[1].plot(e, [h["val_t_error_pct"] for h in history])
    ax[1].set_xlabel("epoch"); ax[1].set_ylabel("val T_error (%)")
    fig.tight_layout(); fig.savefig(path, dpi=100); plt.close(fig)


if __name__ == "__main__":
    main()
