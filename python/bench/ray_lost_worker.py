"""A local Ray campaign with one worker process killed mid-way.

    python python/bench/ray_lost_worker.py OUT [--runs 20] [--seed 0] [--after 30]

Starts `lidarpose.campaign.run_campaign` on 2 workers and, `--after` seconds in, SIGKILLs a
worker that is running a run (Ray names it `ray::_run`). Ray retries the lost run; compare
the summary with `python python/bench/compare_campaigns.py REF OUT/campaign_...json`.
"""

import argparse
import os
import signal
import threading
import time

from lidarpose import campaign


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("out")
    p.add_argument("--runs", type=int, default=20)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--after", type=float, default=30.0)
    a = p.parse_args()
    killed = []

    def killer():
        time.sleep(a.after)
        for pid in campaign.running_run_pids():
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)
            return

    t = threading.Thread(target=killer)
    t.start()
    campaign.run_campaign("lunar-descent", a.runs, a.seed, a.out, workers=2)
    t.join()
    print(f"killed worker processes: {killed}")


if __name__ == "__main__":
    main()
