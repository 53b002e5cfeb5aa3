"""End-to-end tests of the node pair against a real ROS 2 peer (rclpy, Fast DDS).

Run by tests/ros/run.sh inside `unshare -n` (loopback only). Writes a JSON report with the
figures (replan latency, command period jitter, end-to-end result) to --out.
"""

import argparse
import json
import math
import statistics
import subprocess
import sys
import time
from pathlib import Path

import rclpy
from risk_guidance_msgs.msg import GuidanceCommand, PlanStatus, RadarTrack

sys.path.insert(0, str(Path(__file__).parent))
from harness import (DISCOVERY_RETRIES, Flight, Harness, NodeProcs, Patrol, Recorder, radars_of,  # noqa: E402
                     read_bag, route_margin, score, secs, stamp, start_discovered, write_bag)
from world import World  # noqa: E402

FAILURES = []


def check(cond, what):
    print(("  ok   " if cond else "  FAIL ") + what, flush=True)
    if not cond:
        FAILURES.append(what)


def instants(stamps):
    # An update repeated at the same instant (the MPC resumes at once when the first path
    # arrives after a holding command) is one control instant.
    return [s for i, s in enumerate(stamps) if i + 1 == len(stamps) or stamps[i + 1] > s + 1e-6]


def period_stats(stamps, period, skip=()):
    gaps = [b - a for a, b in zip(stamps, stamps[1:])]
    jit = [g - period for i, g in enumerate(gaps) if i not in skip]
    return gaps, jit


def case_e2e(args, world, out):
    print("== end to end: default scenario, malformed input, id churn, node restarts, bag", flush=True)
    rec = Recorder()
    h = Harness(world, rec)
    procs = NodeProcs(args.bin_dir, args.params, args.export, out, external=args.external_nodes,
                      extra={"mpc_node": ["-p", "publish_twist:=true"]})
    start_discovered(h, procs, ("global_planner_node", "mpc_node"))
    f = Flight(h, world, procs, radars_of(world), args.rate)
    marks = {}

    def malformed(fl):
        marks["malformed_t"] = fl.t
        bad = RadarTrack(id="north-west", stamp=stamp(fl.t), antenna_height_agl_m=15.0)
        bad.position.x = float("nan")
        from risk_guidance_msgs.msg import RadarTrackArray
        # An asymmetric position covariance.
        skew = RadarTrack(id="north-west", stamp=stamp(fl.t), antenna_height_agl_m=15.0)
        skew.position.x, skew.position.y = 1000.0, 1000.0
        cov = [0.0] * 9
        cov[0], cov[1], cov[3], cov[4] = 100.0, 50.0, -50.0, 100.0
        skew.position_covariance = cov
        for tracks in ([bad], [skew], [RadarTrack(id="dup", stamp=stamp(fl.t)), RadarTrack(id="dup", stamp=stamp(fl.t))], []):
            a = RadarTrackArray()
            a.header.stamp, a.header.frame_id = stamp(fl.t), "map"
            for tr in tracks:
                if tr.id == "dup":
                    tr.position.x, tr.position.y = 1000.0, 1000.0
            a.tracks = tracks
            h.publish(h.pub_tracks, "/radar_tracks", "risk_guidance_msgs/msg/RadarTrackArray", a)
        h.goal(1e7, 5.0, latched=False)
        # One NaN odometry among the good ones.
        from harness import Uav
        u = Uav(world, float("nan"), fl.uav.y, fl.uav.h, fl.uav.yaw)
        h.odom(fl.t, u, 0.0, 0.0, world.uav["speed_mps"])

    def ghost(k):
        def ev(fl):
            if k is None:
                fl.extra_tracks = []
                return
            g = RadarTrack(id=f"ghost-{k}", stamp=stamp(fl.t), antenna_height_agl_m=15.0, max_range_m=500.0)
            g.position.x, g.position.y = 300.0 + 100 * k, 300.0
            fl.extra_tracks = [g]
        return ev

    def uncertain_ghost(fl):
        # A far, short-range radar with a 30 m (1 sigma) position covariance and a 5 m/s maximum
        # speed: the nodes must carry its uncertainty (the MPC covers it with seven sites).
        g = RadarTrack(id="ghost-uncertain", stamp=stamp(fl.t), antenna_height_agl_m=15.0,
                       max_range_m=500.0, max_speed_m_s=5.0)
        g.position.x, g.position.y = 400.0, 300.0
        cov = [0.0] * 9
        cov[0], cov[4], cov[8] = 900.0, 900.0, 100.0
        g.position_covariance = cov
        marks["uncertain_ghost_t"] = fl.t
        fl.extra_tracks = [g]

    def restart(name):
        def ev(fl):
            marks[f"restart_{name}_t"] = fl.t
            marks[f"refs_before_{name}"] = len(h.refs)
            procs.stop(name)
            procs.start(name)
        return ev

    f.events = [(20.0, malformed), (30.0, ghost(1)), (31.0, ghost(2)), (32.0, ghost(3)), (33.0, ghost(None)),
                (40.0, uncertain_ghost), (50.0, ghost(None))]
    if not args.external_nodes:
        f.events += [(60.0, restart("mpc_node")), (100.0, restart("global_planner_node"))]
    t0 = time.monotonic()
    try:
        reached = f.run(t_max=900.0, goal_radius=world.sc["goal_radius_m"])
        if "refs_before_global_planner_node" in marks:
            # Recovery is judged, not its speed: give a late replan time to arrive.
            try:
                f.wait_for(lambda: len(h.refs) > marks["refs_before_global_planner_node"], 20.0,
                           "the restarted planner's path")
            except AssertionError:
                pass
    finally:
        # Let the last statuses arrive, then stop the nodes.
        h.spin_for(0.5)
        alive = {n: procs.alive(n) for n in ("global_planner_node", "mpc_node")}
        codes = procs.stop_all()
    wall = time.monotonic() - t0
    s = score(world, f)
    period = world.sc["control_period_s"]
    # The restart of the MPC re-anchors its schedule once: that gap is reported, not judged.
    restart_t = marks.get("restart_mpc_node_t", -1)
    stamps = instants(f.cmd_stamps)
    skip = {i for i, (a, b) in enumerate(zip(stamps, stamps[1:])) if a <= restart_t + 1e-6 <= b}
    gaps, jit = period_stats(stamps, period, skip)
    rtf = f.t / f.wall_s if f.wall_s > 0 else 0.0
    print(f"  flown {f.t:.1f} s sim in {f.wall_s:.1f} s wall ({rtf:.1f}x real time), {len(f.cmd_stamps)} commands")
    check(len(h.refs) >= 1, "the reference path arrived")
    check(reached, f"the aircraft reached the goal (t = {f.t:.1f} s)")
    if not args.external_nodes:
        # use_sim_time: the nodes' only /clock reader is rosgraph_msgs/Clock (no second
        # builtin_interfaces/Time reader, no "Inconsistent topic" error).
        logs = "".join(p.read_text() for p in sorted(out.glob("*_node.*.log")))
        check(logs != "" and "Inconsistent topic" not in logs,
              "no 'Inconsistent topic' error in the nodes' logs under use_sim_time")
    check(s["dense_exposed_points"] == 0 and s["dense_below_h_min_points"] == 0,
          f"dense pass (<= {s['dense_spacing_m']} m apart): no point detected or below h_min "
          f"({s['dense_points']} points, peak M/eta {s['dense_peak_metric_ratio']:.3f}, "
          f"lowest AGL {s['dense_min_agl_m']:.1f} m)")
    check(s["exposed_samples"] == 0,
          f"no flown sample detected by the harness's own check ({s['samples']} samples, peak M/eta {s['peak_metric_ratio']:.3f})")
    check(s["below_h_min_samples"] == 0 and s["terrain_contact_samples"] == 0,
          f"strict plant: no sample below h_min or at the ground (lowest AGL {s['min_agl_m']:.1f} m; "
          f"{s['above_h_max_samples']} samples above h_max, highest {s['max_agl_m']:.1f} m)")
    check(rtf >= 10.0, f"ran at >= 10x real time ({rtf:.1f}x)")
    check(all(abs(j) <= f.dt + 1e-6 for j in jit),
          f"a command every control period (max |gap - {period}| = {max(abs(j) for j in jit):.3f} s)")
    st = h.pstat
    text = lambda code: [p.error_msg for p in st if p.error_code == code]  # noqa: E731
    inval = text(PlanStatus.INVALID_INPUT)
    check(any("tracks[0].position.x" in m for m in inval), "NaN track position rejected with a PlanStatus")
    check(any("duplicate" in m for m in inval), "duplicate radar ids rejected with a PlanStatus")
    check(any("tracks[0].position_covariance[1]" in m and "symmetric" in m for m in inval),
          "an asymmetric track covariance rejected with a PlanStatus naming the field")
    ids = {r.id for r in radars_of(world)}
    listed = [m for m in h.mstat if {t.id for t in m.tracks} >= ids]
    check(len(listed) > 0 and all(t.age_s >= -1e-6 and t.uncertainty_radius_m == 0.0
                                  for m in listed for t in m.tracks if t.id in ids),
          f"MpcStatus lists every radar track with its age and (point-track) radius ({len(listed)} statuses)")
    # The uncertain track's radius, computed here: 3 sigma (sqrt of the largest eigenvalue of the
    # horizontal covariance, 30 m) + (v_max + |v|) * age (5 m/s, no velocity).
    ug = [t for m in h.mstat for t in m.tracks if t.id == "ghost-uncertain"]
    check(len(ug) > 0 and all(abs(t.uncertainty_radius_m - (90.0 + 5.0 * t.age_s)) < 1e-3 + 1e-6 * t.uncertainty_radius_m
                              for t in ug),
          f"an uncertain track's radius in MpcStatus is 3 sigma + (v_max + |v|) * age ({len(ug)} reports, "
          f"radii {sorted({round(t.uncertainty_radius_m, 1) for t in ug})[:4]} m)")
    # The uncovered flag (on which the planner replans) says what the reason says.
    unc = [m for m in h.mstat if m.uncertainty_uncovered]
    check(all(m.uncertainty_uncovered == ("constrained by their predicted positions" in m.reason) for m in h.mstat),
          f"MpcStatus.uncertainty_uncovered set exactly when the reason says the cover failed "
          f"({len(unc)} of {len(h.mstat)} statuses)")
    plan_ok = [p for p in st if p.error_code == PlanStatus.NONE]
    check(any({t.id for t in p.tracks} >= ids for p in plan_ok),
          "PlanStatus lists the tracks its plan assumed")
    check(any("empty track array" in m for m in inval), "empty track array rejected with a PlanStatus")
    check(any("churn" in m for m in inval), "radar id churn rejected with a PlanStatus")
    check(len(text(PlanStatus.GOAL_OUTSIDE_MAP)) >= 1, "goal off the map answered with GOAL_OUTSIDE_MAP")
    check(any("rejected input" in m.reason and "pose.pose.position.x" in m.reason for m in h.mstat),
          "NaN odometry rejected, named in an MpcStatus")
    # Each update names the odometry and the reference it used: stamps this harness sent / got.
    sent_odom = {secs(m.header.stamp) for (tp, _, _, m) in rec.rows if tp == "/odom"}
    ref_stamps = {secs(r.header.stamp) for r in h.refs} | {0.0}
    with_state = [m for m in h.mstat if (m.state_stamp.sec, m.state_stamp.nanosec) != (0, 0)]
    ages = sorted(secs(m.header.stamp) - secs(m.state_stamp) for m in with_state)
    # (An odometry sample published just after the clock that triggered an update may be read
    # by it: the age can be one sample period negative.)
    check(len(with_state) > 0 and all(secs(m.state_stamp) in sent_odom for m in with_state)
          and all(secs(m.reference_stamp) in ref_stamps for m in h.mstat),
          f"MpcStatus names a sent odometry stamp and a received reference stamp ({len(with_state)} with a state; "
          f"state age min {ages[0] if ages else float('nan'):.2f} s, median {ages[len(ages) // 2] if ages else float('nan'):.2f} s, "
          f"max {ages[-1] if ages else float('nan'):.2f} s)")
    if not args.external_nodes:
        check(len(h.refs) > marks.get("refs_before_global_planner_node", 1e9),
              "the restarted planner replanned (a new reference path after its restart)")
        after_mpc = [c for c in f.cmd_stamps if c > restart_t]
        check(len(after_mpc) > 5, "the restarted MPC resumed commanding with the latched path")
    check(all(alive.values()), f"both nodes kept running to the end ({alive})")
    # Bag: everything published and received, read back.
    bag = out / "e2e_bag"
    if bag.exists():
        import shutil
        shutil.rmtree(bag)
    ts = write_bag(bag, rec, args.msg_dir)
    counts, first = read_bag(bag, ts)
    check(counts == rec.count, f"bag read back with the count per topic recorded ({counts})")
    o = first.get("/odom")
    check(o is not None and abs(o.pose.pose.position.x - world.sc["start"]["x_m"]) < 1e-6,
          "bag values decode (first odometry x = the start)")
    check(rec.count.get("/guidance_command", 0) == rec.count.get("/mpc_status", -1),
          "one MpcStatus per GuidanceCommand received")
    if not args.external_nodes:
        # Deterministic replay: the bag's inputs through the node cores reproduce every
        # recorded command and reference path bit for bit (the nodes' parameters as run).
        cmd = [str(Path(args.bin_dir) / "risk-guidance"), "replay", str(bag), "--params-file", args.params,
               "-p", f"dem:={procs.dem}", "-p", "publish_twist:=true"]
        t0 = time.monotonic()
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
        line = (r.stdout.strip().splitlines() or ["(no output)"])[-1]
        print(f"  replay ({time.monotonic() - t0:.1f} s): {r.stdout.strip()}", flush=True)
        n_cmd, n_ref = rec.count.get("/guidance_command", 0), rec.count.get("/reference_path", 0)
        check(r.returncode == 0 and f"{n_cmd} guidance commands and {n_ref} reference paths reproduced" in r.stdout,
              f"replay reproduces all {n_cmd} commands and {n_ref} references bit for bit ({line}{r.stderr[-300:]})")
        replay_line = r.stdout.strip()
    else:
        replay_line = None
    check(all(abs(secs(c.valid_until) - secs(c.stamp) - 1.5 * period) < 1e-6 for c in h.cmds),
          f"every GuidanceCommand is valid for 1.5 control periods (valid_until - stamp = {1.5 * period} s)")
    # Whether an update finds itself without a path depends on delivery timing (a restarted MPC
    # may get the latched path before its first update): every one that does must hold.
    holds = [c for c in h.cmds if c.mode == GuidanceCommand.MODE_HOLD]
    pathless = [m for m in h.mstat if "no reference path" in m.reason]
    check(all(not c.feasible for c in holds) and all(m.mode == GuidanceCommand.MODE_HOLD for m in pathless),
          f"every update without a path says MODE_HOLD, every hold is infeasible ({len(pathless)} without a path, "
          f"{len(holds)} holds)")
    if not args.external_nodes:
        pairs = list(zip(h.cmds, h.twists))
        check(len(h.twists) == len(h.cmds) and all(
            abs(t.twist.angular.z - c.heading_rate_rad_s) < 1e-12 and abs(t.twist.linear.z - c.climb_rate_m_s) < 1e-12
            and abs(t.twist.linear.x - c.ground_speed_m_s) < 1e-12 and secs(t.header.stamp) == secs(c.stamp)
            for c, t in pairs), f"a TwistStamped per command with the same rates ({len(h.twists)} twists)")
    return {
        "reached": reached, "sim_time_s": f.t, "wall_s": round(f.wall_s, 2), "real_time_factor": round(rtf, 1),
        "commands": len(f.cmd_stamps), "score": s,
        "command_period_jitter_s": {"max_abs": max(abs(j) for j in jit), "mean": statistics.fmean(jit),
                                    "restart_gap_s": [g for i, g in enumerate(gaps) if i in skip]},
        "mpc_solve_ms": {"median": statistics.median([m.solve_time_s * 1e3 for m in h.mstat if m.candidates > 0]),
                         "max": max(m.solve_time_s * 1e3 for m in h.mstat if m.candidates > 0)},
        "lockstep_hold_wall_s": {"median": statistics.median(f.holds), "max": max(f.holds)},
        "bag_counts": counts, "exit_codes": codes, "total_wall_s": round(wall, 1), "replay": replay_line,
    }


def case_dem(args, out):
    """End to end on a real DEM (the Baja scenario, exported by run.sh) with the strict plant:
    the nodes get the DEM as `dem`, the harness its own copy of the world; judged by the
    harness's own detection and AGL-band check."""
    print("== end to end on a real DEM (strict plant)", flush=True)
    world = World(args.dem_export)
    rec = Recorder()
    h = Harness(world, rec)
    logs = out / "dem_case"
    logs.mkdir(exist_ok=True)
    # The nodes load the same scenario (mission, radar model) with the exported DEM as `dem`.
    model = ["-p", f"scenario:={args.dem_scenario}", "-p", f"data_dir:={args.data_dir}"]
    procs = NodeProcs(args.bin_dir, args.params, args.dem_export, logs,
                      extra={"global_planner_node": model, "mpc_node": model})
    start_discovered(h, procs, ("global_planner_node", "mpc_node"))
    f = Flight(h, world, procs, radars_of(world), args.rate)
    try:
        reached = f.run(t_max=900.0, goal_radius=world.sc["goal_radius_m"])
    finally:
        h.spin_for(0.5)
        alive = {n: procs.alive(n) for n in ("global_planner_node", "mpc_node")}
        procs.stop_all()
        # Its latched goal must not reach the next case's planner.
        h.destroy_node()
    s = score(world, f)
    rtf = f.t / f.wall_s if f.wall_s > 0 else 0.0
    print(f"  {world.sc['name']}: flown {f.t:.1f} s sim in {f.wall_s:.1f} s wall ({rtf:.1f}x), {len(f.cmd_stamps)} commands")
    check(reached, f"real DEM: the aircraft reached the goal (t = {f.t:.1f} s)")
    check(s["dense_exposed_points"] == 0 and s["dense_below_h_min_points"] == 0,
          f"dense pass (<= {s['dense_spacing_m']} m apart): no point detected or below h_min "
          f"({s['dense_points']} points, peak M/eta {s['dense_peak_metric_ratio']:.3f}, "
          f"lowest AGL {s['dense_min_agl_m']:.1f} m)")
    check(s["exposed_samples"] == 0,
          f"real DEM: no flown sample detected (peak M/eta {s['peak_metric_ratio']:.3f})")
    check(s["below_h_min_samples"] == 0 and s["terrain_contact_samples"] == 0,
          f"real DEM, strict plant: no sample below h_min or at the ground (lowest AGL {s['min_agl_m']:.1f} m; "
          f"{s['above_h_max_samples']} samples above h_max, highest {s['max_agl_m']:.1f} m)")
    check(all(alive.values()), f"real DEM: both nodes kept running ({alive})")
    return {"scenario": world.sc["name"], "reached": reached, "sim_time_s": f.t, "wall_s": round(f.wall_s, 2),
            "real_time_factor": round(rtf, 1), "commands": len(f.cmd_stamps), "score": s}


def pick_intruder(world, ref, t_now, pos, radars_now):
    """A static radar position whose coverage exposes the route ahead (with sigma_max) but not
    the aircraft now: among positions exposing at least 3 sampled waypoints, the one whose
    worst exposure is the most marginal (lowest peak M/eta), so that a masked detour is
    likely to exist."""
    ahead = [wp for wp in ref.waypoints if t_now + 40 <= wp.eta_s <= t_now + 160][::3]
    best = None
    step = 1500.0
    xs = [step * i for i in range(1, int((world.cols - 1) * world.cell / step))]
    ys = [step * j for j in range(1, int((world.rows - 1) * world.cell / step))]
    for x in xs:
        for y in ys:
            if math.hypot(x - pos[0], y - pos[1]) < 12000:
                continue
            site = [(x, y, 15.0)]
            m_now, _ = world.detection(pos[0], pos[1], pos[2], None, site)
            if m_now >= 0.5 * world.eta:
                continue
            ratios = [world.detection(wp.position.x, wp.position.y, wp.altitude_asl_m, None, site)[0] / world.eta
                      for wp in ahead]
            n = sum(1 for r in ratios if r >= 1.0)
            if n >= 3 and (best is None or max(ratios) < best[3]):
                best = (n, x, y, max(ratios))
    return best


# Sim seconds a replan as slow as the first plan may take in the replan case.
REPLAN_SIM_BUDGET_S = 40.0


def case_replan(args, world, out):
    print("== radar-intelligence update: a new radar across the route", flush=True)
    rec = Recorder()
    h = Harness(world, rec)
    procs = NodeProcs(args.bin_dir, args.params, args.export, out / "replan")
    (out / "replan").mkdir(exist_ok=True)
    start_discovered(h, procs, ("global_planner_node", "mpc_node"))
    radars = radars_of(world)
    f = Flight(h, world, procs, radars, min(args.rate, 25.0))
    info = {}

    def intrude(fl):
        ref = h.refs[-1]
        pick = pick_intruder(world, ref, fl.t, (fl.uav.x, fl.uav.y, fl.uav.h), fl.radar_positions(fl.t))
        assert pick is not None, "no intruder position exposes the route"
        n, x, y, peak = pick
        info.update(t=fl.t, x=x, y=y, exposed_waypoints_sampled=n, peak_ratio_on_old_route=peak, refs_before=len(h.refs),
                    status_before=len(h.pstat))
        fl.radars.append(Patrol("intruder", [(x, y), (x, y)], 0.0, "ping_pong", 0.0, 15.0))
        info["wall"] = time.monotonic()
        fl.h.tracks(fl.t, fl.radars)
        # Tracks as the planner knows them at the update: constant-velocity predictions.
        info["tracks"] = [(p.id, *p.state(fl.t)[0], *p.state(fl.t)[1], p.antenna) for p in fl.radars]
        info["old_ref"] = ref
        # Until the replan arrives, fly at a real-time factor at which a replan as slow as the
        # first plan (wall) takes at most REPLAN_SIM_BUDGET_S of sim time: the route is exposed
        # 40-160 s ahead, and a real aircraft flies at 1x (the harness's 25x would turn a 10 s
        # wall replan into 250 s of flight).
        slow = min(fl.rate, max(1.0, REPLAN_SIM_BUDGET_S / max(fl.first_plan_wait_s, 0.1)))
        info["rate_until_replan"] = slow
        print(f"  first plan took {fl.first_plan_wait_s:.1f} s wall: {slow:.1f}x until the replan arrives", flush=True)
        fl.set_rate(slow)

    def restore_rate(fl):
        if "rate_until_replan" in info and not info.get("rate_restored"):
            if any(secs(r.header.stamp) >= info["t"] - 1e-6 for r in h.refs[info["refs_before"]:]):
                info["rate_restored"] = fl.t
                fl.set_rate(fast)

    fast = f.rate
    f.on_step = restore_rate
    f.events = [(30.0, intrude)]
    try:
        reached = f.run(t_max=900.0, goal_radius=world.sc["goal_radius_m"])
    finally:
        h.spin_for(0.5)
        procs.stop_all()
    s = score(world, f)
    new_refs = [r for r in h.refs[info["refs_before"]:] if secs(r.header.stamp) >= info["t"] - 1e-6]
    check(len(new_refs) >= 1, f"a replan was published after the update ({len(new_refs)} new paths"
          + ("" if new_refs else f"; plan status since: {[p.error_msg for p in h.pstat[info['status_before']:]][-3:]}")
          + ")")
    latency = None
    if new_refs:
        r = new_refs[0]
        latency = h.wall_of[id(r)] - info["wall"]
        recv_sim = [t for (topic, _, t, m) in rec.rows if m is r][0] * 1e-9
        sim_latency = recv_sim - info["t"]
        print(f"  replan latency: {latency:.3f} s wall, {sim_latency:.2f} s sim (control period {world.sc['control_period_s']} s)")
        t_upd = info["t"]

        def cv(t):
            return [(x + vx * (t - t_upd), y + vy * (t - t_upd), hr) for (_, x, y, vx, vy, hr) in info["tracks"]]
        old = [wp for wp in info["old_ref"].waypoints if wp.eta_s >= t_upd]
        from types import SimpleNamespace
        worst_old = route_margin(world, SimpleNamespace(waypoints=old), cv)
        worst_new = route_margin(world, r, cv)
        (out / "replan" / "new_reference.json").write_text(json.dumps({
            "tracks_at_update": info["tracks"], "t_update": t_upd,
            "waypoints": [[w.position.x, w.position.y, w.altitude_asl_m, w.eta_s, w.detection_margin]
                          for w in r.waypoints]}))
        check(worst_old >= 1.0, f"the old route was exposed by the new radar (worst M/eta {worst_old:.2f})")
        check(worst_new < 1.0, f"the new route keeps its margin against every known radar (worst M/eta {worst_new:.3f})")
        st = [p for p in h.pstat[info["status_before"]:] if p.error_code == PlanStatus.NONE]
        check(any("radar set changed" in p.error_msg and "intruder" in p.error_msg for p in st),
              "the PlanStatus names the new radar as the reason")
        info.update(latency_wall_s=latency, latency_sim_s=sim_latency, worst_old=worst_old, worst_new=worst_new)
    check(s["dense_exposed_points"] == 0 and s["dense_below_h_min_points"] == 0,
          f"dense pass (<= {s['dense_spacing_m']} m apart): no point detected or below h_min "
          f"({s['dense_points']} points, peak M/eta {s['dense_peak_metric_ratio']:.3f}, "
          f"lowest AGL {s['dense_min_agl_m']:.1f} m)")
    check(s["exposed_samples"] == 0,
          f"no flown sample detected after the update (peak M/eta {s['peak_metric_ratio']:.3f})")
    # Reported, not judged: after a radar appears across the route, reaching the goal depends on
    # how long the replan takes in harness time (the MPC holds back while the old route is seen).
    print(f"  goal {'reached' if reached else 'not reached'} (t = {f.t:.1f} s)")
    info.pop("old_ref", None)
    info.pop("tracks", None)
    info.pop("wall", None)
    return {"reached": reached, "score": s, **info}


def case_period(args, world, out):
    """Wall-clock operation (use_sim_time false): command period jitter of the real timer."""
    print("== wall-clock control period (use_sim_time false, 10 periods)", flush=True)
    rec = Recorder()
    h = Harness(world, rec)
    (out / "period").mkdir(exist_ok=True)
    procs = NodeProcs(args.bin_dir, args.params, args.export, out / "period", sim_time=False)
    start_discovered(h, procs, ("global_planner_node", "mpc_node"))
    radars = radars_of(world)
    s, g = world.sc["start"], world.sc["goal"]
    from harness import Uav
    uav = Uav(world, s["x_m"], s["y_m"], s["h_asl_m"], s["yaw_rad"])
    period = world.sc["control_period_s"]
    arrivals = []
    try:
        h.goal(g["x_m"], g["y_m"])
        t_end = None
        last_tracks = 0.0
        t_start = time.monotonic()
        while True:
            now = time.time()
            h.t_ns = int(now * 1e9)
            h.odom(now, uav, 0.0, 0.0, world.uav["speed_mps"])
            if now - last_tracks > 1.0:
                h.tracks(now, radars)
                last_tracks = now
                if not h.refs:
                    h.goal(g["x_m"], g["y_m"])  # until discovery has surely happened
            n = len(h.cmds)
            h.spin_for(0.1)
            if len(h.cmds) > n:
                arrivals.append(h.wall_of[id(h.cmds[-1])])
            if t_end is None and h.refs:
                t_end = time.monotonic() + 10 * period + 1.0
            if t_end is not None and time.monotonic() > t_end:
                break
            if t_end is None and time.monotonic() - t_start > 60:
                check(False, "a reference path within 60 s on the wall clock")
                break
    finally:
        procs.stop_all()
    stamps = [secs(c.stamp) for c in h.cmds]
    gaps = [b - a for a, b in zip(stamps, stamps[1:])][1:]
    arr_gaps = [b - a for a, b in zip(arrivals, arrivals[1:])][1:]
    check(len(gaps) >= 8, f"commands every period on the wall clock ({len(stamps)} commands)")
    jit = [g - period for g in gaps] or [0.0]
    arr_jit = [g - period for g in arr_gaps] or [0.0]
    print(f"  stamp period jitter: max |gap - {period}| = {max(abs(j) for j in jit) * 1e3:.1f} ms; "
          f"arrival jitter: max {max(abs(j) for j in arr_jit) * 1e3:.1f} ms, median {statistics.median([abs(j) for j in arr_jit]) * 1e3:.1f} ms")
    return {"commands": len(stamps), "stamp_jitter_ms": {"max_abs": max(abs(j) for j in jit) * 1e3,
                                                          "median_abs": statistics.median([abs(j) for j in jit]) * 1e3},
            "arrival_jitter_ms": {"max_abs": max(abs(j) for j in arr_jit) * 1e3,
                                  "median_abs": statistics.median([abs(j) for j in arr_jit]) * 1e3}}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin-dir", required=True)
    ap.add_argument("--params", required=True)
    ap.add_argument("--export", required=True)
    ap.add_argument("--msg-dir", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--rate", type=float, default=40.0)
    ap.add_argument("--case", default="all", choices=["all", "e2e", "dem", "replan", "period"])
    ap.add_argument("--dem-export", default=None,
                    help="an exported real-DEM scenario (risk-guidance export) for the dem case")
    ap.add_argument("--dem-scenario", default="config/scenarios/baja.yaml",
                    help="the scenario YAML that --dem-export was exported from")
    ap.add_argument("--data-dir", default="../shared/data/dem",
                    help="where the scenario's DEM name resolves")
    ap.add_argument("--external-nodes", action="store_true",
                    help="the nodes are started elsewhere (docker compose): no restarts, e2e only")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    world = World(args.export)
    rclpy.init()
    report = {}
    try:
        if args.case in ("all", "e2e"):
            report["e2e"] = case_e2e(args, world, out)
        if args.case in ("all", "dem") and args.dem_export and not args.external_nodes:
            report["dem"] = case_dem(args, out)
        if args.case in ("all", "replan") and not args.external_nodes:
            report["replan"] = case_replan(args, world, out)
        if args.case in ("all", "period") and not args.external_nodes:
            report["period"] = case_period(args, world, out)
    finally:
        report["discovery_retries"] = DISCOVERY_RETRIES
        (out / "report.json").write_text(json.dumps(report, indent=2, default=str))
        rclpy.try_shutdown()
    print(f"report: {out / 'report.json'}")
    if FAILURES:
        print(f"{len(FAILURES)} check(s) failed:")
        for x in FAILURES:
            print("  -", x)
        sys.exit(1)
    print("ROS 2 harness: all checks passed")


if __name__ == "__main__":
    main()
