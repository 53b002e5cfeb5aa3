#!/usr/bin/env python3
"""A campaign fanned out over a local two-worker Ray cluster equals the campaign run at once.

Starts a Ray head with no CPUs and two worker nodes of one CPU each (ray.cluster_utils), runs
launch_py/ray_experiment.py against it as a separate driver process (as on a real cluster),
and checks: the shards ran on both worker nodes; the merged trials.csv and summary.json are
byte-identical to a single `risk-guidance experiment` run; tables.md is identical apart from
the MPC solve-time table (wall times). Must run inside a network namespace with only loopback
(tests/ray/run.sh does `unshare -n`).
"""

import json
import os
import subprocess
import sys
import tempfile

import yaml
from ray.cluster_utils import Cluster

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
BIN = os.environ.get("RISK_GUIDANCE_BIN", os.path.join(ROOT, "target", "release", "risk-guidance"))


def without_solve_times(md):
    keep, skipping = [], False
    for line in md.splitlines():
        if line.startswith("MPC solve time per update"):
            skipping = True
        elif skipping and not (line.startswith("|") or line == ""):
            skipping = False
        if not skipping:
            keep.append(line)
    return "\n".join(keep)


def main():
    tmp = tempfile.mkdtemp(prefix="rg_ray_", dir=os.environ.get("RAY_TMPDIR"))
    with open(os.path.join(ROOT, "config", "scenarios", "default.yaml"), encoding="utf-8") as f:
        sc = yaml.safe_load(f)
    sc["sim"]["max_time_s"] = 60.0  # a few MPC updates per trial: this test is about the fan-out
    scenario = os.path.join(tmp, "short.yaml")
    with open(scenario, "w", encoding="utf-8") as f:
        yaml.safe_dump(sc, f)
    campaign = ["--suite", "ablation", "--trials", "6", "--seed", "3"]

    single = os.path.join(tmp, "single")
    subprocess.run([BIN, "experiment", *campaign, "--scenario", scenario, "--jobs", "2",
                    "--out", single], check=True, stdout=subprocess.DEVNULL)

    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 0})
    workers = [cluster.add_node(num_cpus=1) for _ in range(2)]
    cluster.wait_for_nodes()
    try:
        merged = os.path.join(tmp, "ray")
        subprocess.run([sys.executable, os.path.join(ROOT, "launch_py", "ray_experiment.py"),
                        "--address", cluster.address, "--shards", "4", "--binary", BIN,
                        "--ship-binary", "--scenario", scenario, "--out", merged, "--", *campaign],
                       check=True, timeout=900)
    finally:
        cluster.shutdown()

    with open(os.path.join(merged, "ray_shards.json"), encoding="utf-8") as f:
        record = json.load(f)
    worker_ids = {w.node_id for w in workers}
    used = {t["node_id"] for t in record["tasks"]}
    assert sorted(t["index"] for t in record["tasks"]) == [0, 1, 2, 3], record["tasks"]
    assert used <= worker_ids, f"a shard ran off the worker nodes: {used} vs {worker_ids}"
    assert len(used) == 2, f"the shards ran on {len(used)} worker node(s), expected 2"

    def read(d, name):
        with open(os.path.join(d, name), encoding="utf-8") as f:
            return f.read()

    for name in ("trials.csv", "summary.json"):
        assert read(single, name) == read(merged, name), f"{name}: merge differs from the single run"
    a, b = read(single, "tables.md"), read(merged, "tables.md")
    assert without_solve_times(a) == without_solve_times(b), "tables.md differs"
    rows = len(read(merged, "trials.csv").splitlines()) - 1
    assert rows == 6 * 3, rows
    print(f"ray campaign: 4 shards on {len(used)} worker nodes, {rows} rows, "
          f"identical to the single run; wall {record['wall_s']:.1f} s")


if __name__ == "__main__":
    main()
