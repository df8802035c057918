"""Monte Carlo campaigns on a Ray cluster (issue #20).

    python -m lidarpose.campaign --scenario lunar-descent --runs N --seed K [--address ADDR] --out DIR

Each run is one Ray task (``lidarpose._lidarpose.campaign_run``: run i of seed K, every row,
as ``lidarpose-verify campaign`` runs it), retried when its worker is lost. The driver merges
the per-run records in run order and writes the same ``campaign_<scenario>_<seed>.md`` and
``.json`` as ``lidarpose-verify campaign`` (the same Rust code); for the same seeds the per-run
figures are identical (all but the measured latency). Without ``--address`` a local Ray
instance is started with ``--workers`` CPUs (default: all).

A cluster: ``ray start --head`` on one node, ``ray start --address HEAD:6379`` on the others
(each with this package installed and the models folder at the same path, or
``LIDARPOSE_MODELS`` set), then ``--address HEAD:6379`` here. Without Ray, see the package
README for a Slurm array.
"""

import argparse
import os
import sys
import time

from . import _lidarpose


def _run(scenario, seed, i, models):
    return _lidarpose.campaign_run(scenario, seed, i, models)


def running_run_pids():
    """The process ids of this machine's Ray workers that are running a run now (Ray titles
    such a process ``ray::_run``), for fault drills: kill one and its run is retried."""
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/cmdline", "rb") as f:
                    if f.read().startswith(b"ray::_run"):
                        yield int(entry)
            except OSError:
                pass


def run_campaign(scenario, runs, seed, out, address=None, workers=None, models=None, retries=3):
    """Runs the campaign on Ray and writes its summary under ``out``; returns the
    requirements (a list of dicts with ``pass``)."""
    import ray

    started_here = not ray.is_initialized()
    if started_here:
        if address:
            ray.init(address=address, log_to_driver=False)
        else:
            ray.init(num_cpus=workers or os.cpu_count(), include_dashboard=False, log_to_driver=False)
    try:
        task = ray.remote(num_cpus=1, max_retries=retries)(_run)
        start = time.time()
        refs = [task.remote(scenario, seed, i, models) for i in range(runs)]
        records = ray.get(refs)
        wall_s = time.time() - start
        used = workers or int(ray.cluster_resources().get("CPU", 1))
        return _lidarpose.campaign_write(scenario, seed, records, wall_s, used, str(out))
    finally:
        if started_here:
            ray.shutdown()


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m lidarpose.campaign", description=__doc__.split("\n")[0])
    p.add_argument("--scenario", required=True, choices=["lunar-descent", "drone-mockup"])
    p.add_argument("--runs", type=int, default=100)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--address", default=None, help="a Ray cluster's head (default: start a local instance)")
    p.add_argument("--workers", type=int, default=None, help="CPUs of the local instance (default: all)")
    p.add_argument("--models", default=None, help="the models folder (default: $LIDARPOSE_MODELS, else the repository's)")
    p.add_argument("--retries", type=int, default=3, help="retries of a run whose worker is lost")
    p.add_argument("--out", default="out/campaign")
    a = p.parse_args(argv)
    reqs = run_campaign(a.scenario, a.runs, a.seed, a.out, a.address, a.workers, a.models, a.retries)
    for r in reqs:
        print(f"{'pass' if r['pass'] else 'FAIL'}  {r['text']}: {r['measured']:.3f} (limit {r['limit']:.3f})")
    print(f"wrote {a.out}/campaign_{a.scenario}_{a.seed}.md and .json")
    return 0 if all(r["pass"] for r in reqs) else 1


if __name__ == "__main__":
    sys.exit(main())
