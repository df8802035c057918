"""Markdown tables shaped like the paper's Table 5 from `evaluate.py` reports (one JSON per
model and split), for models/MODEL_CARD.md.

    .venv/bin/python tables.py runs/*/test_report.json
"""
import json
import sys
from pathlib import Path


def row(name, r):
    mae, std = r["rpy_mae_deg"], r["rpy_std_deg"]
    return (f"| {name} | {r['t_error_pct_mean']:.2f} | {r['t_error_pct_median']:.2f} | {r['e_t_m_mean']:.3g} | "
            + " | ".join(f"{m:.3f} ± {s:.3f}" for m, s in zip(mae, std))
            + f" | {r['rotation_error_deg_model']:.3f} | {r['rotation_error_deg_no_rotation']:.3f} |")


def main():
    reports = [json.loads(Path(p).read_text()) | {"_path": p} for p in sys.argv[1:]]
    for scenario in sorted({r["scenario"] for r in reports}):
        for split in sorted({r["split"] for r in reports}):
            rs = [r for r in reports if r["scenario"] == scenario and r["split"] == split]
            if not rs:
                continue
            print(f"\n**{scenario}, {split} split ({rs[0]['sequences']} sequences)**\n")
            print("| model | T_error mean (%) | T_error median (%) | e^T (m) | roll MAE ± std (°) | pitch MAE ± std (°) "
                  "| yaw MAE ± std (°) | rotation error (°/frame) | no-rotation error (°/frame) |")
            print("|---|---|---|---|---|---|---|---|---|")
            for r in rs:
                print(row(r.get("preset", Path(r["_path"]).parent.name), r))
            for r in rs:
                bands = ", ".join(f"{k}: {100 * v:.1f} %" for k, v in r["translation_rel_error_by_altitude_band"].items())
                b = r["bias_eq3"]
                print(f"\n- {r.get('preset', Path(r['_path']).parent.name)}: per-frame translation error by band: {bands}; "
                      f"translation bias (m, mean over frames) [{b[9]:.3g}, {b[10]:.3g}, {b[11]:.3g}]")


if __name__ == "__main__":
    main()
