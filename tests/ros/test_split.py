"""A split deployment under network faults (run by tests/ros/split.sh inside its namespaces).

The planner runs in the ground-station namespace, the MPC in the aircraft namespace, this
harness (rclpy plant, radar feed, clock, goal) in the simulator namespace; the three are joined
through a switch namespace whose userspace switch (netem_switch.py) impairs only ground<->air
traffic: 20 % loss and 200 ms delay each way for the whole flight, and a 30 s cut (100 % loss). Faults,
in simulated time:
  * t = 30 s: kill -9 the MPC and restart it (it must get the latched path over the lossy link);
  * t = 60 s: kill -9 the planner and restart it (goal and tracks again, a new path);
  * t = 90 s: cut the ground<->air link for 30 s (wall); 2 s into the cut kill -9 and restart
    the MPC, which has then no path: it must keep commanding a terrain-safe fallback whose
    status says why, and take the latched path once the link is back.
Each restart follows its kill at once (--restart-after-s 0). A restarted node that shows no
sign of life within --health-s is restarted again by the harness's supervisor (at most
--max-restarts times; the count is reported), as a deployment's supervisor would.
Judged by the harness's own detection and AGL-band check (world.py); recovery times are
reported in split.json.
"""

import argparse
import json
import sys
import time
from pathlib import Path

import rclpy
from risk_guidance_msgs.msg import MpcStatus

sys.path.insert(0, str(Path(__file__).parent))
from harness import (DISCOVERY_RETRIES, Flight, Harness, NodeProcs, Recorder, radars_of, score,  # noqa: E402
                     secs, start_discovered)
from world import World  # noqa: E402

FAILURES = []


def check(cond, what):
    print(("  ok   " if cond else "  FAIL ") + what, flush=True)
    if not cond:
        FAILURES.append(what)


class Link:
    """The ground<->air link's impairment: the control file of tests/ros/netem_switch.py."""

    def __init__(self, control):
        self.control = Path(control)

    def impair(self, loss, delay_ms):
        tmp = self.control.with_suffix(".tmp")
        tmp.write_text(json.dumps({"loss": loss, "delay_ms": delay_ms}))
        tmp.replace(self.control)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin-dir", required=True)
    ap.add_argument("--params", required=True)
    ap.add_argument("--export", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--ground-ns", required=True)
    ap.add_argument("--air-ns", required=True)
    ap.add_argument("--link-control", required=True, help="netem_switch.py's control file")
    ap.add_argument("--rate", type=float, default=2.0)
    ap.add_argument("--cut-s", type=float, default=30.0)
    ap.add_argument("--restart-after-s", type=float, default=0.0,
                    help="wall seconds between kill -9 and the restart (a supervisor's back-off)")
    ap.add_argument("--health-s", type=float, default=20.0,
                    help="wall seconds a restarted node has to show life before it is restarted again")
    ap.add_argument("--max-restarts", type=int, default=3)
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    link = Link(args.link_control)
    lossy = (0.2, 200.0)
    link.impair(*lossy)

    rclpy.init()
    world = World(args.export)
    rec = Recorder()
    h = Harness(world, rec)
    # The goal is sent once, latched; the planner reads it transient-local, so a planner
    # restarted after kill -9 (or across the link cut) gets it back from DDS alone.
    h.goal_repeat_s = None
    procs = NodeProcs(args.bin_dir, args.params, args.export, out,
                      netns={"global_planner_node": args.ground_ns, "mpc_node": args.air_ns},
                      extra={"global_planner_node": ["-p", "goal_durability:=transient_local"]})
    # Started as every harness case starts them: a node whose endpoints the harness has not
    # discovered after 30 s is restarted once (the sporadic RustDDS / Fast DDS discovery miss
    # of docs/PERFORMANCE.md, session 15); the restart is reported in split.json.
    start_discovered(h, procs, ("global_planner_node", "mpc_node"))
    f = Flight(h, world, procs, radars_of(world), args.rate, hold_timeout=90.0)
    marks = {}

    # A supervisor: a node restarted after kill -9 that shows no sign of life (the MPC: a
    # status; the planner: a path) within --health-s is killed and started again, at most
    # --max-restarts times. The attempts are reported.
    sup = {}

    def kill_restart(name, key):
        def ev(fl):
            marks[key] = {"sim_t": fl.t, "wall": time.monotonic(), "refs": len(h.refs),
                          "mstat": len(h.mstat)}
            procs.kill9(name)
            # A supervisor's restart back-off (systemd RestartSec=, a launch respawn delay).
            time.sleep(args.restart_after_s)
            procs.start(name)
            n_refs, n_stat = len(h.refs), len(h.mstat)
            alive = (lambda: len(h.mstat) > n_stat) if name == "mpc_node" else (lambda: len(h.refs) > n_refs)
            sup[key] = {"name": name, "t": time.monotonic(), "starts": 1, "alive": alive, "done": False}
        return ev

    def supervise():
        for st in sup.values():
            if st["done"]:
                continue
            if st["alive"]():
                st["done"] = True
            elif time.monotonic() - st["t"] > args.health_s and st["starts"] <= args.max_restarts:
                print(f"  supervisor: {st['name']} silent for {args.health_s} s: kill -9 and start again",
                      flush=True)
                procs.kill9(st["name"])
                procs.start(st["name"])
                st["t"], st["starts"] = time.monotonic(), st["starts"] + 1

    def cut(fl):
        marks["cut"] = {"sim_t": fl.t, "wall": time.monotonic(), "mstat": len(h.mstat)}
        link.impair(1.0, lossy[1])

    def mpc_in_cut(fl):
        kill_restart("mpc_node", "mpc_in_cut")(fl)

    def restore_when_due(fl):
        supervise()
        # The cut lasts cut_s of wall time, whatever the simulated time does meanwhile.
        if "cut" in marks and "restored" not in marks and time.monotonic() - marks["cut"]["wall"] >= args.cut_s:
            link.impair(*lossy)
            marks["restored"] = {"sim_t": fl.t, "wall": time.monotonic(), "mstat": len(h.mstat)}

    f.events = [(30.0, kill_restart("mpc_node", "mpc_restart")),
                (60.0, kill_restart("global_planner_node", "planner_restart")),
                (90.0, cut), (92.0, mpc_in_cut)]
    f.on_step = restore_when_due
    t0 = time.monotonic()
    try:
        reached = f.run(t_max=1200.0, goal_radius=world.sc["goal_radius_m"])
    finally:
        h.spin_for(0.5)
        alive = {n: procs.alive(n) for n in ("global_planner_node", "mpc_node")}
        procs.stop_all()
    wall = time.monotonic() - t0
    s = score(world, f)

    def wall_of(m):
        return h.wall_of.get(id(m), 0.0)

    def first_after(store, mark, pred=lambda m: True):
        for m in store[mark.get("mstat", mark.get("refs", 0)):]:
            if pred(m) and wall_of(m) >= mark["wall"]:
                return m
        return None

    following = lambda m: m.mode in (MpcStatus.MODE_NORMAL, MpcStatus.MODE_STALL)  # noqa: E731
    rec_t = {}
    for key in ("mpc_restart", "mpc_in_cut"):
        if key in marks:
            m = first_after(h.mstat, marks[key])
            rec_t[key + "_first_command_wall_s"] = round(wall_of(m) - marks[key]["wall"], 3) if m else None
    if "mpc_restart" in marks:
        m = first_after(h.mstat, marks["mpc_restart"], following)
        rec_t["mpc_restart_path_following_wall_s"] = round(wall_of(m) - marks["mpc_restart"]["wall"], 3) if m else None
    if "planner_restart" in marks:
        mk = marks["planner_restart"]
        new = [r for r in h.refs[mk["refs"]:] if wall_of(r) >= mk["wall"]]
        rec_t["planner_restart_new_path_wall_s"] = round(wall_of(new[0]) - mk["wall"], 3) if new else None
    in_cut = []
    if "mpc_in_cut" in marks and "restored" in marks:
        a, b = marks["mpc_in_cut"]["wall"], marks["restored"]["wall"]
        in_cut = [m for m in h.mstat if a <= wall_of(m) < b]
        m = first_after(h.mstat, marks["restored"], following)
        rec_t["after_cut_path_following_wall_s"] = round(wall_of(m) - b, 3) if m else None
    print(f"  flown {f.t:.1f} s sim in {f.wall_s:.1f} s wall; recovery {rec_t}; "
          f"starts per restart {({k: v['starts'] for k, v in sup.items()})}", flush=True)
    check(reached, f"the aircraft reached the goal (t = {f.t:.1f} s)")
    check(s["dense_exposed_points"] == 0 and s["dense_below_h_min_points"] == 0,
          f"dense pass (<= {s['dense_spacing_m']} m apart): no point detected or below h_min "
          f"({s['dense_points']} points, peak M/eta {s['dense_peak_metric_ratio']:.3f}, "
          f"lowest AGL {s['dense_min_agl_m']:.1f} m)")
    check(s["exposed_samples"] == 0,
          f"no flown sample detected by the harness's own check ({s['samples']} samples, "
          f"peak M/eta {s['peak_metric_ratio']:.3f})")
    check(s["below_h_min_samples"] == 0 and s["terrain_contact_samples"] == 0,
          f"no sample below h_min or at the ground (lowest AGL {s['min_agl_m']:.1f} m)")
    check(rec_t.get("mpc_restart_path_following_wall_s") is not None,
          "the MPC killed with -9 came back and followed the latched path over the lossy link")
    check(rec_t.get("planner_restart_new_path_wall_s") is not None,
          "the planner killed with -9 came back with goal and tracks and published a path")
    check("restored" in marks, "the link was cut and restored")
    check(len(in_cut) > 0 and all(m.mode == MpcStatus.MODE_HOLD and "no reference path" in m.reason
                                  for m in in_cut),
          f"during the cut the restarted MPC kept commanding a terrain-safe hold (MODE_HOLD) that says why "
          f"({len(in_cut)} statuses: {in_cut[0].reason if in_cut else '-'})")
    check(rec_t.get("after_cut_path_following_wall_s") is not None,
          "after the cut the MPC took the latched path and followed it again")
    check(all(alive.values()), f"both nodes were running at the end ({alive})")
    report = {"reached": reached, "sim_time_s": f.t, "wall_s": round(wall, 1), "score": s,
              "recovery": rec_t, "cut_statuses": len(in_cut),
              "cut_reason": in_cut[0].reason if in_cut else None,
              "link": {"loss": lossy[0], "delay_ms": lossy[1], "cut_s": args.cut_s},
              "restart_after_s": args.restart_after_s,
              "starts_per_restart": {k: v["starts"] for k, v in sup.items()},
              "discovery_retries": DISCOVERY_RETRIES}
    (out / "split.json").write_text(json.dumps(report, indent=2, default=float))
    h.destroy_node()
    rclpy.shutdown()
    if FAILURES:
        print(f"{len(FAILURES)} check(s) failed", flush=True)
        sys.exit(1)
    print("split deployment: all checks passed", flush=True)


if __name__ == "__main__":
    main()
