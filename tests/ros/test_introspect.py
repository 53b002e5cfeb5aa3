"""The nodes as ROS 2 tools see them, checked from plain rclpy (no project helper on the client
side beyond starting the nodes and feeding the default scenario's world):

  * parameters: `rcl_interfaces` services of both nodes: list (every parameter declared,
    node and model keys), get, describe (read-only flags, constraints), set (a valid change
    of a run-time parameter succeeds and is visible; an out-of-range value, a read-only key,
    a wrong type and an undeclared name are refused with a reason naming key and value;
    atomic sets are all or nothing), `/parameter_events`;
  * `/rosout`: both nodes' log lines arrive (rcl_interfaces/msg/Log, named after the node);
  * a plain volatile `goal_pose` publisher (what RViz and `ros2 topic pub` use): no
    incompatible-QoS event on either side, exactly one plan (one PlanStatus) for one goal;
  * RViz markers: `plan_markers` (latched; the reference coloured by its own detection
    margins, a range gate of R_max per radar, forecasts) and `mpc_markers` (the first-step
    fan, green/red by feasibility, radar sites per predicted instant, the status text),
    checked against the ReferencePath, the scenario and MpcStatus received beside them;
  * the `compute_reference_path` action: a goal is planned (feedback, SUCCEEDED, the result's
    reference equals the one published on reference_path), an off-map goal is ABORTED with
    Nav2's GOAL_OUTSIDE_MAP (204), `use_start` returns a path without publishing one, and a
    cancel of a goal that cannot be planned yet (stale state) ends CANCELED with the previous
    goal and reference kept;
  * no ERROR line and no "Inconsistent topic" in the nodes' logs (the `/clock` reader).

Run inside `unshare -n` (tests/ros/run.sh). Writes introspect.json to --out.
"""

import argparse
import json
import sys
import time
from pathlib import Path

import rclpy
from geometry_msgs.msg import PoseStamped
from rcl_interfaces.msg import Log, Parameter, ParameterEvent, ParameterType, ParameterValue
from rcl_interfaces.srv import (DescribeParameters, GetParameters, ListParameters, SetParameters,
                                SetParametersAtomically)
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from action_msgs.msg import GoalStatus
from rclpy.action import ActionClient
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from risk_guidance_msgs.action import ComputeReferencePath
from risk_guidance_msgs.msg import MpcStatus, PlanStatus, ReferencePath
from visualization_msgs.msg import Marker, MarkerArray

sys.path.insert(0, str(Path(__file__).parent))
from harness import DISCOVERY_RETRIES, Harness, NodeProcs, Recorder, radars_of, start_discovered  # noqa: E402
from world import World  # noqa: E402

FAILURES = []


def check(cond, what):
    print(("  ok   " if cond else "  FAIL ") + what, flush=True)
    if not cond:
        FAILURES.append(what)


def call(node, client, req, timeout=10.0):
    if not client.wait_for_service(timeout_sec=timeout):
        raise AssertionError(f"service {client.srv_name} not available")
    fut = client.call_async(req)
    end = time.monotonic() + timeout
    while not fut.done() and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    if not fut.done():
        raise AssertionError(f"service {client.srv_name}: no answer in {timeout} s")
    return fut.result()


def pvalue(v):
    pv = ParameterValue()
    if isinstance(v, bool):
        pv.type, pv.bool_value = ParameterType.PARAMETER_BOOL, v
    elif isinstance(v, int):
        pv.type, pv.integer_value = ParameterType.PARAMETER_INTEGER, v
    elif isinstance(v, float):
        pv.type, pv.double_value = ParameterType.PARAMETER_DOUBLE, v
    else:
        pv.type, pv.string_value = ParameterType.PARAMETER_STRING, v
    return pv


def plain(pv):
    return {1: pv.bool_value, 2: pv.integer_value, 3: pv.double_value, 4: pv.string_value,
            8: list(pv.double_array_value), 7: list(pv.integer_array_value),
            9: list(pv.string_array_value)}.get(pv.type)


class Params:
    """rclpy clients of one node's parameter services."""

    def __init__(self, h, node):
        self.h = h
        mk = lambda t, s: h.create_client(t, f"/{node}/{s}")  # noqa: E731
        self.list = mk(ListParameters, "list_parameters")
        self.get = mk(GetParameters, "get_parameters")
        self.describe = mk(DescribeParameters, "describe_parameters")
        self.set = mk(SetParameters, "set_parameters")
        self.atomic = mk(SetParametersAtomically, "set_parameters_atomically")

    def names(self):
        return list(call(self.h, self.list, ListParameters.Request()).result.names)

    def value(self, name):
        return plain(call(self.h, self.get, GetParameters.Request(names=[name])).values[0])

    def desc(self, name):
        return call(self.h, self.describe, DescribeParameters.Request(names=[name])).descriptors[0]

    def put(self, **kv):
        req = SetParameters.Request(parameters=[Parameter(name=k.replace("__", "."), value=pvalue(v))
                                                for k, v in kv.items()])
        return list(call(self.h, self.set, req).results)

    def put_atomic(self, kv):
        req = SetParametersAtomically.Request(parameters=[Parameter(name=k, value=pvalue(v)) for k, v in kv.items()])
        return call(self.h, self.atomic, req).result


def margin_rgb(margin, eta):
    # The colour rule of docs (src/ros/markers.rs), restated: red detected, green unseen,
    # yellow-orange visible below the threshold.
    if margin <= 0:
        return "red"
    if margin >= eta * (1 - 1e-9):
        return "green"
    return "amber"


def colour_name(c):
    if c.r == 1.0 and c.g == 0.0:
        return "red"
    if c.g > 0.7 and c.r < 0.5:
        return "green"
    if c.r == 1.0 and 0.4 < c.g < 1.0 and c.b == 0.0:
        return "amber"
    return "?"


def check_markers(world, refs, plan_markers, mpc_markers, mstats, report):
    check(bool(refs) and bool(plan_markers) and bool(mpc_markers),
          f"reference_path, plan_markers and mpc_markers arrived ({len(refs)}, {len(plan_markers)}, {len(mpc_markers)})")
    if not (refs and plan_markers and mpc_markers):
        return
    ref = refs[-1]
    pm = [a for a in plan_markers if any(m.ns == "reference" for m in a.markers)]
    check(bool(pm), "plan_markers carry the reference")
    if not pm:
        return
    a = pm[-1].markers
    check(a[0].action == Marker.DELETEALL, "plan_markers start with DELETEALL")
    line = next(m for m in a if m.ns == "reference")
    eta = world.eta
    want = [margin_rgb(w.detection_margin, eta) for w in ref.waypoints]
    got = [colour_name(c) for c in line.colors]
    check(line.type == Marker.LINE_STRIP and len(line.points) == len(ref.waypoints) and got == want,
          f"the reference line is coloured by its margins ({len(got)} points: "
          f"{ {k: got.count(k) for k in set(got)} })")
    n_radars = len(world.sc["radars"])
    gates = [m for m in a if m.ns == "radar_gate"]
    r_max = world.radar_eq["r_max_m"]
    check(len(gates) == n_radars and all(abs(m.scale.x - 2 * r_max) < 1e-6 for m in gates),
          f"one range gate of diameter 2 R_max per radar ({len(gates)} / {n_radars})")
    check(sum(m.ns == "radar_forecast" and len(m.points) > 1 for m in a) == n_radars,
          "one forecast line per radar")
    labels = sorted(m.text for m in a if m.ns == "radar_label")
    check(labels == sorted(r["id"] for r in world.sc["radars"]), f"radar labels are the track ids ({labels})")
    ms = [x for x in mpc_markers if any(m.ns == "first_step" and m.points for m in x.markers)]
    check(bool(ms), "an mpc_markers array from a solved update")
    if not ms:
        return
    b = ms[-1].markers
    fan = next(m for m in b if m.ns == "first_step")
    green = sum(colour_name(c) == "green" for c in fan.colors)
    check(len(fan.colors) == len(fan.points) > 0, f"the first-step fan: {len(fan.points)} candidates, {green} feasible")
    sites = next(m for m in b if m.ns == "radar_sites")
    check(len(sites.points) > 0 and len(sites.points) % n_radars == 0,
          f"radar sites per predicted instant ({len(sites.points)} = {len(sites.points) // max(n_radars, 1)} x {n_radars})")
    text = next(m for m in b if m.ns == "mpc_status").text
    stamp = ms[-1].markers[1].header.stamp
    st = [s for s in mstats if s.header.stamp == stamp]
    check(bool(st) and f"{st[0].feasible_count}/{st[0].candidates} feasible" in text,
          f"the status text matches that update's MpcStatus ({text[:60]!r})")
    report["markers"] = {"plan": len(a), "mpc": len(b), "fan": len(fan.points), "fan_feasible": green}


def wait(h, fut, timeout, feed=None):
    end = time.monotonic() + timeout
    while not fut.done() and time.monotonic() < end:
        if feed:
            feed()
        h.spin_for(0.1)
    if not fut.done():
        raise AssertionError(f"no answer in {timeout} s")
    return fut.result()


def diagnose(h, procs):
    """On a failure: what the rclpy graph knows of each node's endpoints, and the nodes' logs
    (printed after the report: a CI log keeps only the tail of the output)."""
    lines = ["-- diagnosis: the rclpy graph"]
    try:
        lines.append(f"   nodes: {sorted(h.get_node_names())}")
        for t in ("/mpc_markers", "/mpc_status", "/rosout", "/plan_markers", "/reference_path"):
            pubs = [(i.node_name, str(i.qos_profile.reliability).split(".")[-1],
                     str(i.qos_profile.durability).split(".")[-1]) for i in h.get_publishers_info_by_topic(t)]
            subs = [i.node_name for i in h.get_subscriptions_info_by_topic(t)]
            lines.append(f"   {t}: publishers {pubs}; subscriptions {subs}")
    except Exception as e:  # diagnosis only
        lines.append(f"   (graph query failed: {e!r})")
    lines.append(procs.report(lines=25))
    return "\n".join(lines)


def pose(x, y, z=0.0, yaw=0.0):
    import math
    p = PoseStamped()
    p.header.frame_id = "map"
    p.pose.position.x, p.pose.position.y, p.pose.position.z = x, y, z
    p.pose.orientation.z, p.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    return p


def check_action(h, world, refs, uav, radars, report):
    ac = ActionClient(h, ComputeReferencePath, "compute_reference_path")
    check(ac.wait_for_server(timeout_sec=10.0), "the compute_reference_path action server is up")
    fresh = {"on": True}

    def feed():
        if fresh["on"]:
            now = time.time()
            h.odom(now, uav, 0.0, 0.0, world.uav["speed_mps"])
            h.tracks(now, radars)

    def run(goal, timeout=120.0):
        fb = []
        gh = wait(h, ac.send_goal_async(goal, feedback_callback=lambda m: fb.append(m.feedback)), 10.0, feed)
        if not gh.accepted:
            return None, fb, gh
        r = wait(h, gh.get_result_async(), timeout, feed)
        return r, fb, gh

    g = world.sc["goal"]
    n_refs = len(refs)
    goal = ComputeReferencePath.Goal(goal=pose(g["x_m"] - 500.0, g["y_m"]))
    r, fb, _ = run(goal)
    res = r.result
    check(r.status == GoalStatus.STATUS_SUCCEEDED and res.error_code == 0 and len(res.reference.waypoints) > 1
          and len(res.path.poses) == len(res.reference.waypoints),
          f"a goal is planned: SUCCEEDED, {len(res.reference.waypoints)} waypoints ({res.error_msg!r})")
    check(len(fb) >= 1 and all(f.elapsed_time.sec >= 0 for f in fb), f"feedback arrived ({len(fb)} messages)")
    end = time.monotonic() + 10
    while len(refs) <= n_refs and time.monotonic() < end:
        feed()
        h.spin_for(0.1)
    check(len(refs) > n_refs and [w.position for w in refs[-1].waypoints] == [w.position for w in res.reference.waypoints],
          "the result's reference is the one published on reference_path")
    r, _, _ = run(ComputeReferencePath.Goal(goal=pose(1e7, 5.0)))
    check(r.status == GoalStatus.STATUS_ABORTED and r.result.error_code == 204,
          f"an off-map goal: ABORTED, GOAL_OUTSIDE_MAP ({r.result.error_code}, {r.result.error_msg!r})")
    s = world.sc["start"]
    n_refs = len(refs)
    r, _, _ = run(ComputeReferencePath.Goal(goal=pose(g["x_m"], g["y_m"]),
                                             start=pose(s["x_m"], s["y_m"], s["h_asl_m"], s["yaw_rad"]),
                                             use_start=True))
    h.spin_for(2.0)
    check(r.status == GoalStatus.STATUS_SUCCEEDED and len(r.result.reference.waypoints) > 1 and len(refs) == n_refs,
          f"use_start: a path is returned ({len(r.result.reference.waypoints)} waypoints) and nothing is published "
          f"({len(refs) - n_refs} new references; {r.result.error_msg!r})")
    # Cancel: with the state stale (no odometry for > state_timeout_s) the goal cannot be planned yet.
    fresh["on"] = False
    h.spin_for(6.0)
    n_refs = len(refs)
    gh = wait(h, ac.send_goal_async(ComputeReferencePath.Goal(goal=pose(g["x_m"], g["y_m"] - 500.0))), 10.0)
    h.spin_for(1.0)
    wait(h, gh.cancel_goal_async(), 10.0)
    r = wait(h, gh.get_result_async(), 20.0)
    fresh["on"] = True
    h.spin_for(3.0)
    check(r.status == GoalStatus.STATUS_CANCELED and r.result.error_code == 901 and len(refs) == n_refs,
          f"a cancel: CANCELED (901), no new plan ({r.status}, {r.result.error_msg!r}, {len(refs) - n_refs} new references)")
    report["action"] = {"waypoints": len(res.reference.waypoints), "feedback": len(fb)}
    ac.destroy()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin-dir", required=True)
    ap.add_argument("--params", required=True)
    ap.add_argument("--export", required=True)
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    out = Path(args.out) / "introspect"
    out.mkdir(parents=True, exist_ok=True)
    rclpy.init()
    world = World(args.export)
    h = Harness(world, Recorder())
    h.goal_repeat_s = None  # one goal message, from a plain volatile publisher below
    procs = NodeProcs(args.bin_dir, args.params, args.export, out, sim_time=False)
    report = {}
    diagnosis = ""
    rosout, events, statuses = [], [], []
    incompatible = {"publisher": 0, "subscription": 0}

    def inc(kind):
        def f(_ev):
            incompatible[kind] += 1
        return f

    h.create_subscription(Log, "/rosout", rosout.append,
                          QoSProfile(depth=1000, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                                     reliability=ReliabilityPolicy.RELIABLE),
                          event_callbacks=SubscriptionEventCallbacks(incompatible_qos=inc("subscription")))
    h.create_subscription(ParameterEvent, "/parameter_events", events.append, 100)
    h.create_subscription(PlanStatus, "plan_status", statuses.append, 100)
    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE)
    plan_markers, mpc_markers, refs, mstats = [], [], [], []
    h.create_subscription(MarkerArray, "plan_markers", plan_markers.append, latched)
    h.create_subscription(MarkerArray, "mpc_markers", mpc_markers.append, 10)
    h.create_subscription(ReferencePath, "reference_path", refs.append, latched)
    h.create_subscription(MpcStatus, "mpc_status", mstats.append, 10)
    goal_pub = h.create_publisher(PoseStamped, "goal_pose", 10,
                                  event_callbacks=PublisherEventCallbacks(incompatible_qos=inc("publisher")))
    start_discovered(h, procs, ("global_planner_node", "mpc_node"))
    try:
        planner, mpc = Params(h, "global_planner_node"), Params(h, "mpc_node")
        # -- list / get / describe
        pn, mn = planner.names(), mpc.names()
        report["parameters"] = {"global_planner_node": len(pn), "mpc_node": len(mn)}
        print(f"  global_planner_node: {len(pn)} parameters, mpc_node: {len(mn)}", flush=True)
        for need in ("use_sim_time", "frame_id", "replan_deviation_m", "goal_durability", "planner.max_expansions",
                     "uav.speed_kmh", "radar.r_max_m"):
            check(need in pn, f"planner declares {need}")
        for need in ("control_period_s", "state_timeout_s", "mpc.weights.risk", "mpc.n1", "rcs.sigma_front_m2", "radar.sigma_ref_m2"):
            check(need in mn, f"mpc_node declares {need}")
        check(planner.value("replan_deviation_m") == 1000.0, "get replan_deviation_m = 1000.0 (params file)")
        check(mpc.value("mpc.dt_s") == mpc.value("control_period_s"), "mpc.dt_s reads as control_period_s")
        d = planner.desc("frame_id")
        check(d.read_only and "frame" in d.description, f"frame_id is read-only and described ({d.description!r})")
        d = planner.desc("replan_deviation_m")
        check(not d.read_only and d.floating_point_range and d.floating_point_range[0].to_value == 1e6,
              "replan_deviation_m is settable, with its range [0, 1e6]")
        check(not mpc.desc("mpc.weights.risk").read_only and mpc.desc("mpc.n1").read_only,
              "mpc.weights.* settable, mpc.n1 read-only")
        # -- set
        r = planner.put(replan_deviation_m=500.0)
        check(r[0].successful and planner.value("replan_deviation_m") == 500.0, "set replan_deviation_m 500 takes effect")
        r = planner.put(replan_deviation_m=250)  # an integer for a double
        check(r[0].successful and planner.value("replan_deviation_m") == 250.0, "an integer is accepted for a double")
        r = planner.put(replan_deviation_m=-5.0)
        check(not r[0].successful and "replan_deviation_m" in r[0].reason and "-5" in r[0].reason,
              f"an out-of-range value is refused naming key and value ({r[0].reason!r})")
        check(planner.value("replan_deviation_m") == 250.0, "... and nothing changed")
        r = planner.put(frame_id="odom")
        check(not r[0].successful and "read-only" in r[0].reason, f"a read-only key is refused ({r[0].reason!r})")
        r = planner.put(state_timeout_s="long")
        check(not r[0].successful and "double" in r[0].reason, f"a wrong type is refused ({r[0].reason!r})")
        r = planner.put(no_such_key=1.0)
        check(not r[0].successful and "not declared" in r[0].reason, f"an undeclared name is refused ({r[0].reason!r})")
        r = mpc.put(mpc__weights__risk=2.5, state_timeout_s=0.0)
        check(r[0].successful and not r[1].successful and "state_timeout_s" in r[1].reason,
              f"set_parameters answers per parameter ({r[1].reason!r})")
        check(mpc.value("mpc.weights.risk") == 2.5, "mpc.weights.risk = 2.5 took effect")
        r = mpc.put_atomic({"mpc.weights.risk": 3.0, "mpc.weights.tracking": -1.0})
        check(not r.successful and "mpc.weights.tracking" in r.reason, f"an atomic set with one bad value fails ({r.reason!r})")
        check(mpc.value("mpc.weights.risk") == 2.5, "... and changes nothing")
        r = mpc.put_atomic({"mpc.weights.risk": 3.0, "track_timeout_s": 60.0})
        check(r.successful and mpc.value("mpc.weights.risk") == 3.0 and mpc.value("track_timeout_s") == 60.0,
              "an atomic set of good values applies all")
        # The test's aircraft stays parked at the start: without this the planner (rightly)
        # replans whenever the parked aircraft falls replan_lag_s behind the reference's
        # schedule, and on a slow machine such a replan lands inside the action checks below.
        r = planner.put(replan_lag_s=0.0)
        check(r[0].successful and planner.value("replan_lag_s") == 0.0, "set replan_lag_s 0 (the aircraft is parked)")
        h.spin_for(1.0)
        changed = [(e.node, p.name) for e in events for p in e.changed_parameters]
        check(("/global_planner_node", "replan_deviation_m") in changed and ("/mpc_node", "mpc.weights.risk") in changed,
              f"/parameter_events reports the changes ({len(changed)} changed entries)")
        report["parameter_events"] = len(changed)

        # -- one goal from a plain volatile publisher: one plan
        radars = radars_of(world)
        s, g = world.sc["start"], world.sc["goal"]
        from harness import Uav
        uav = Uav(world, s["x_m"], s["y_m"], s["h_asl_m"], s["yaw_rad"])
        end = time.monotonic() + 30
        while goal_pub.get_subscription_count() < 1 and time.monotonic() < end:
            now = time.time()
            h.odom(now, uav, 0.0, 0.0, world.uav["speed_mps"])
            h.tracks(now, radars)
            h.spin_for(0.2)
        # At least one reader: a planner restarted by start_discovered leaves its first
        # participant's reader matched until that participant's lease runs out, so the count
        # may briefly be 2. One plan per goal is checked below from the plan statuses.
        readers = goal_pub.get_subscription_count()
        nodes = sorted({i.node_name for i in h.get_subscriptions_info_by_topic("/goal_pose")})
        check(readers >= 1, f"the planner's goal reader matched the volatile publisher ({readers} reader(s), nodes {nodes})")
        n0 = len(statuses)
        msg = PoseStamped()
        msg.header.frame_id = "map"
        msg.pose.position.x, msg.pose.position.y, msg.pose.orientation.w = g["x_m"], g["y_m"], 1.0
        goal_pub.publish(msg)
        end = time.monotonic() + 60
        plans = []
        while time.monotonic() < end:
            now = time.time()
            h.odom(now, uav, 0.0, 0.0, world.uav["speed_mps"])
            h.tracks(now, radars)
            h.spin_for(0.2)
            plans = [st for st in statuses[n0:] if st.error_msg.startswith("plan #")]
            if plans and time.monotonic() > end - 55:
                # Give a duplicate reply time to show up.
                h.spin_for(3.0)
                plans = [st for st in statuses[n0:] if st.error_msg.startswith("plan #")]
                break
        check(len(plans) == 1, f"one goal message, one plan status ({[p.error_msg for p in plans]})")
        # -- markers
        end = time.monotonic() + 30
        def solved(ma):
            return any(m.ns == "first_step" and m.points for m in ma.markers)
        while time.monotonic() < end and not (refs and any(solved(a) for a in mpc_markers)
                                              and any(any(m.ns == "reference" for m in a.markers) for a in plan_markers)):
            now = time.time()
            h.odom(now, uav, 0.0, 0.0, world.uav["speed_mps"])
            h.tracks(now, radars)
            h.spin_for(0.2)
        check_markers(world, refs, plan_markers, mpc_markers, mstats, report)
        check_action(h, world, refs, uav, radars, report)
        check(incompatible == {"publisher": 0, "subscription": 0},
              f"no incompatible-QoS event on the rclpy side ({incompatible})")
        # -- rosout
        h.spin_for(1.0)
        names = {m.name for m in rosout}
        check({"global_planner_node", "mpc_node"} <= names,
              f"/rosout carries both nodes' logs ({len(rosout)} lines from {sorted(names)})")
        check(any("parameter replan_deviation_m set to 500" in m.msg for m in rosout),
              "a parameter change is logged on /rosout")
        report["rosout_lines"] = len(rosout)
    finally:
        if FAILURES:
            diagnosis = diagnose(h, procs)
        codes = procs.stop_all()
        h.destroy_node()
        rclpy.shutdown()
    check(all(c == 0 for c in codes.values()), f"both nodes exit 0 on SIGINT ({codes})")
    for name in ("global_planner_node", "mpc_node"):
        text = (out / f"{name}.1.log").read_text()
        # rustdds cannot leave the multicast group on exit here: the test's namespace has
        # only loopback (no multicast device). Environmental; every other ERROR counts.
        bad = [ln for ln in text.splitlines() if (" ERROR " in ln and "leave_multicast_group" not in ln)
               or "Inconsistent topic" in ln or "ncompatible" in ln]
        check(not bad, f"{name}: no ERROR / inconsistent-topic / incompatible-QoS line ({bad[:3]})")
    report["discovery_retries"] = DISCOVERY_RETRIES
    report["failures"] = FAILURES
    (out / "introspect.json").write_text(json.dumps(report, indent=2))
    print(json.dumps(report, indent=2))
    if diagnosis:
        print(diagnosis, flush=True)
    sys.exit(1 if FAILURES else 0)


if __name__ == "__main__":
    main()
