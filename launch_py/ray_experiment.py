#!/usr/bin/env python3
"""Fans an ``experiment`` campaign out over a Ray cluster and merges it.

Every shard ``i/N`` is one Ray task that runs ``risk-guidance experiment ... --shard i/N`` on
whichever node Ray picks, packs the shard directory (tables, trials.csv, solve times,
shard.json) into the task's result, and the driver unpacks all of them and runs
``risk-guidance experiment merge``. The shards are deterministic slices of the trials, so a
task that dies with its node is simply run again (``--retries``), and the merged tables are
those of the campaign run on one machine.

What every node needs:
  * the ``risk-guidance`` binary: at the same path on every node (``--binary``), or shipped
    from the driver through Ray's object store (``--ship-binary``; same OS and CPU family);
  * the scenario: the driver reads ``--scenario`` and ships its text with each task;
  * the DEM a scenario names: under the same ``--data-dir`` on every node (or use the
    embedded synthetic default). The merge refuses shards whose scenario fingerprints differ,
    so a node with another DEM cannot slip in.

Usage (after ``ray start --head`` on one machine and ``ray start --address HEAD:6379`` on the
others)::

    python launch_py/ray_experiment.py --address auto --shards 8 --out out/campaign -- \
        --suite compare --trials 50 --seed 1

Everything after ``--`` is passed to ``risk-guidance experiment`` (not ``--shard``, ``--out``,
``--jobs`` or ``--scenario``, which the driver sets). ``ray_shards.json`` in the output
records which node ran which shard and for how long.
"""

import argparse
import io
import json
import os
import shutil
import socket
import stat
import subprocess
import sys
import tarfile
import tempfile
import time

import ray

RESERVED = ("--shard", "--out", "--jobs", "--scenario")


def _run_shard(binary_path, binary_blob, scenario_text, data_dir, argv, index, count, jobs):
    """Runs one shard in a scratch directory on this node; returns its files as a tar."""
    started = time.time()
    with tempfile.TemporaryDirectory(prefix="rg_shard_") as tmp:
        binary = binary_path
        if binary_blob is not None:
            binary = os.path.join(tmp, "risk-guidance")
            with open(binary, "wb") as f:
                f.write(binary_blob)
            os.chmod(binary, stat.S_IRWXU)
        cmd = [binary]
        if data_dir:
            cmd += ["--data-dir", data_dir]
        cmd += ["experiment", *argv, "--shard", f"{index}/{count}", "--jobs", str(jobs)]
        if scenario_text is not None:
            scenario = os.path.join(tmp, "scenario.yaml")
            with open(scenario, "w", encoding="utf-8") as f:
                f.write(scenario_text)
            cmd += ["--scenario", scenario]
        out = os.path.join(tmp, "out")
        cmd += ["--out", out]
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if proc.returncode != 0:
            raise RuntimeError(
                f"shard {index}/{count} on {socket.gethostname()}: exit {proc.returncode}: "
                f"{proc.stderr.strip()[-2000:]}"
            )
        buf = io.BytesIO()
        with tarfile.open(fileobj=buf, mode="w:gz") as tar:
            tar.add(out, arcname=f"shard_{index:05d}")
        return {
            "index": index,
            "node_id": ray.get_runtime_context().get_node_id(),
            "host": socket.gethostname(),
            "wall_s": time.time() - started,
            "tar": buf.getvalue(),
        }


def main():
    argv = sys.argv[1:]
    passthrough = []
    if "--" in argv:
        cut = argv.index("--")
        argv, passthrough = argv[:cut], argv[cut + 1 :]
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--address", default=None,
                   help="Ray cluster address (auto, HOST:PORT, ray://HOST:10001); "
                        "default: start a local Ray")
    p.add_argument("--shards", type=int, required=True, help="number of shards N (>= 1)")
    p.add_argument("--jobs-per-shard", type=int, default=1,
                   help="threads (and Ray CPUs) per shard task")
    p.add_argument("--binary", default="target/release/risk-guidance",
                   help="risk-guidance on every node (or on the driver with --ship-binary)")
    p.add_argument("--ship-binary", action="store_true",
                   help="send the driver's binary to the nodes through the object store")
    p.add_argument("--scenario", default=None, help="scenario YAML (read here, shipped)")
    p.add_argument("--data-dir", default=None, help="DEM directory on every node")
    p.add_argument("--retries", type=int, default=2,
                   help="reruns of a shard whose worker or node died")
    p.add_argument("--out", required=True, help="output directory of the merged campaign")
    args = p.parse_args(argv)
    if args.shards < 1:
        p.error(f"--shards must be >= 1, got {args.shards}")
    if args.jobs_per_shard < 1:
        p.error(f"--jobs-per-shard must be >= 1, got {args.jobs_per_shard}")
    for a in passthrough:
        if a.split("=")[0] in RESERVED:
            p.error(f"{a} is set by the driver; give it before '--' or drop it")
    binary = os.path.abspath(args.binary)
    if not os.access(binary, os.X_OK) and (args.ship_binary or args.address is None):
        p.error(f"--binary {binary} is not an executable file here")
    scenario_text = None
    if args.scenario:
        with open(args.scenario, encoding="utf-8") as f:
            scenario_text = f.read()

    ray.init(address=args.address, log_to_driver=False)
    blob = None
    if args.ship_binary:
        with open(binary, "rb") as f:
            blob = ray.put(f.read())
    task = ray.remote(num_cpus=args.jobs_per_shard, max_retries=args.retries)(_run_shard)
    started = time.time()
    pending = [
        task.remote(None if args.ship_binary else binary, blob, scenario_text, args.data_dir,
                    passthrough, i, args.shards, args.jobs_per_shard)
        for i in range(args.shards)
    ]
    results = []
    try:
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            r = ray.get(done[0])
            results.append(r)
            print(f"shard {r['index']}/{args.shards} done on {r['host']} "
                  f"(node {r['node_id'][:8]}) in {r['wall_s']:.1f} s", flush=True)
    except Exception:
        for ref in pending:
            ray.cancel(ref, force=True)
        raise
    finally:
        ray.shutdown()

    shards_dir = os.path.join(args.out, "shards")
    if os.path.isdir(shards_dir):
        shutil.rmtree(shards_dir)
    os.makedirs(shards_dir)
    dirs = []
    for r in sorted(results, key=lambda r: r["index"]):
        with tarfile.open(fileobj=io.BytesIO(r["tar"]), mode="r:gz") as tar:
            tar.extractall(shards_dir, filter="data")
        dirs.append(os.path.join(shards_dir, f"shard_{r['index']:05d}"))
    merge_bin = binary if os.access(binary, os.X_OK) else "risk-guidance"
    subprocess.run([merge_bin, "experiment", "merge", *dirs, "--out", args.out], check=True,
                   stdout=subprocess.DEVNULL)
    record = {
        "shards": args.shards,
        "wall_s": time.time() - started,
        "tasks": [{k: v for k, v in r.items() if k != "tar"}
                  for r in sorted(results, key=lambda r: r["index"])],
    }
    with open(os.path.join(args.out, "ray_shards.json"), "w", encoding="utf-8") as f:
        json.dump(record, f, indent=2)
    nodes = len({r["node_id"] for r in results})
    print(f"merged {args.shards} shards from {nodes} node(s) in {record['wall_s']:.1f} s "
          f"into {args.out}")


if __name__ == "__main__":
    main()
