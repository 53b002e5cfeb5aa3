"""`risk-guidance simulate --bag DIR` writes a rosbag2 MCAP bag that rosbags reads back with the
right types, counts and values (cross-checked against the CSV files of the same run)."""

import csv
import math
import subprocess
import sys
import tempfile
from pathlib import Path

from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

ROOT = Path(__file__).resolve().parents[2]
failures = []


def check(cond, what):
    print(("  ok   " if cond else "  FAIL ") + what)
    if not cond:
        failures.append(what)


with tempfile.TemporaryDirectory() as d:
    d = Path(d)
    out, bag = d / "sim", d / "run_bag"
    subprocess.run([str(ROOT / "target/release/risk-guidance"), "simulate", "--trials", "1", "--seed", "3",
                    "--no-figures", "--out", str(out), "--bag", str(bag)], check=True, stdout=subprocess.DEVNULL)
    traj = list(csv.DictReader(open(out / "trajectory_000.csv")))
    ref = list(csv.DictReader(open(out / "reference_000.csv")))
    want = {"/odom": "nav_msgs/msg/Odometry", "/guidance_command": "risk_guidance_msgs/msg/GuidanceCommand",
            "/reference_path": "risk_guidance_msgs/msg/ReferencePath", "/plan": "nav_msgs/msg/Path",
            "/radar_tracks": "risk_guidance_msgs/msg/RadarTrackArray"}
    with AnyReader([bag], default_typestore=get_typestore(Stores.LATEST)) as rd:
        types = {c.topic: c.msgtype for c in rd.connections}
        check(types == want, f"topics and types: {types}")
        counts, firsts, lasts = {}, {}, {}
        for conn, t, raw in rd.messages():
            m = rd.deserialize(raw, conn.msgtype)
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            firsts.setdefault(conn.topic, (t, m))
            lasts[conn.topic] = (t, m)
        meta = {c.topic: c.msgcount for c in rd.connections}
    check(counts == meta, f"messages read = counts in metadata.yaml ({counts})")
    check(counts["/odom"] == len(traj), f"one odometry per trajectory sample ({counts['/odom']} vs {len(traj)})")
    t_end = float(traj[-1]["t_s"])
    check(abs(counts["/guidance_command"] - math.ceil(t_end / 3.0)) <= 1,
          f"one command per 3 s control period ({counts['/guidance_command']} over {t_end:.1f} s)")
    t, o = lasts["/odom"]
    row = traj[-1]
    check(abs(o.pose.pose.position.x - float(row["x_m"])) < 0.01 and abs(o.pose.pose.position.y - float(row["y_m"])) < 0.01
          and abs(o.pose.pose.position.z - float(row["h_asl_m"])) < 0.01 and abs(t * 1e-9 - float(row["t_s"])) < 0.01,
          "last odometry = last trajectory row (x, y, z, time)")
    _, rp = firsts["/reference_path"]
    check(len(rp.waypoints) == len(ref), f"reference waypoints = reference CSV rows ({len(rp.waypoints)})")
    _, tr = firsts["/radar_tracks"]
    check(len(tr.tracks) == 3 and tr.tracks[0].id == "north-west", "radar tracks decode with their ids")
    _, c = firsts["/guidance_command"]
    check(abs(c.ground_speed_m_s - 600 / 3.6) < 1e-9, "command ground speed = 600 km/h")
if failures:
    sys.exit(f"{len(failures)} bag check(s) failed")
print("simulate --bag: all checks passed")
