"""The Ray campaign: the same per-run figures as the single-machine campaign, and every
run present exactly once when a worker process is killed mid-way."""

import json
import os
import signal
import threading
import time

import pytest

import lidarpose

ray = pytest.importorskip("ray")
from lidarpose import campaign  # noqa: E402

RUNS, SEED = 3, 7


def per_run(path):
    """The per-run records without the measured latency (wall time, not a figure)."""
    c = json.loads(path.read_text())
    for r in c["records"]:
        for row in r["rows"]:
            row.pop("latency_p50_ms")
    return c


@pytest.fixture(scope="module")
def single_machine(tmp_path_factory):
    out = tmp_path_factory.mktemp("local")
    lidarpose.campaign_local("lunar-descent", RUNS, SEED, str(out))
    return per_run(out / f"campaign_lunar-descent_{SEED}.json")


def test_the_ray_campaign_gives_the_single_machine_figures(single_machine, tmp_path):
    reqs = campaign.run_campaign("lunar-descent", RUNS, SEED, tmp_path, workers=2)
    assert all(r["pass"] for r in reqs), reqs
    got = per_run(tmp_path / f"campaign_lunar-descent_{SEED}.json")
    assert got["records"] == single_machine["records"]
    assert got["rows"] == single_machine["rows"]
    assert got["requirements"] == single_machine["requirements"]
    assert (tmp_path / f"campaign_lunar-descent_{SEED}.md").read_text().count("\n") > 10


def test_a_killed_worker_loses_no_run(single_machine, tmp_path):
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        killed = []

        def kill_one_worker():
            # Once a run is under way, kill the worker process that runs it.
            deadline = time.time() + 120
            while time.time() < deadline and not killed:
                for pid in campaign.running_run_pids():
                    time.sleep(1.0)
                    os.kill(pid, signal.SIGKILL)
                    killed.append(pid)
                    return
                time.sleep(0.1)

        killer = threading.Thread(target=kill_one_worker)
        killer.start()
        campaign.run_campaign("lunar-descent", RUNS, SEED, tmp_path)
        killer.join()
    finally:
        ray.shutdown()
    assert killed, "no worker was killed"
    got = per_run(tmp_path / f"campaign_lunar-descent_{SEED}.json")
    assert [r["terrain_seed"] for r in got["records"]] == [r["terrain_seed"] for r in single_machine["records"]]
    assert got["records"] == single_machine["records"]
