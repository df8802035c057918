"""Compares campaign summaries (campaign_<scenario>_<seed>.json) with a reference.

    python python/bench/compare_campaigns.py REF.json OTHER.json [...]

Prints, for each, whether its per-run records and row distributions equal the reference's
(all but each run's measured latency), how many runs it holds and how many distinct ones,
its wall time and workers.
"""

import json
import sys


def load(path):
    c = json.load(open(path))
    for r in c["records"]:
        for row in r["rows"]:
            row.pop("latency_p50_ms")
    return c


def main():
    ref = load(sys.argv[1])
    for path in sys.argv[2:]:
        c = load(path)
        seeds = [r["terrain_seed"] for r in c["records"]]
        print(
            f"{path}: records equal {c['records'] == ref['records']}, rows equal {c['rows'] == ref['rows']}, "
            f"{len(seeds)} runs ({len(set(seeds))} distinct), wall {c['wall_s']:.1f} s, {c['threads']} workers"
        )


if __name__ == "__main__":
    main()
