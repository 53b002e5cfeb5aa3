"""rclpy harness for global_planner_node + mpc_node (run inside a loopback-only namespace).

It simulates the aircraft (integrates the received GuidanceCommand with the MODEL section 2
kinematics and publishes nav_msgs/Odometry), publishes /clock and moving radar tracks, sends a
goal, and judges the flown trajectory with its own detection check (world.py) from the DEM and
the radar truth. The simulation runs in lockstep with the MPC: whenever a command is due (one
control period after the last one) the clock is held until it arrives, so the aircraft never
flies a stale command because the harness outran the nodes.
"""

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import rclpy
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, TwistStamped
from nav_msgs.msg import Odometry, Path as NavPath
from rcl_interfaces.msg import Log
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from risk_guidance_msgs.msg import (GuidanceCommand, MpcStatus, PlanStatus, RadarTrack,
                                    RadarTrackArray, ReferencePath)

from world import Patrol, Uav, World

LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
RELIABLE = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE,
                      history=HistoryPolicy.KEEP_LAST)


def stamp(t):
    sec = int(math.floor(t))
    return Time(sec=sec, nanosec=min(int(round((t - sec) * 1e9)), 999_999_999))


def secs(s):
    return s.sec + s.nanosec * 1e-9


class NodeProcs:
    """Starts and restarts the two Rust nodes."""

    def __init__(self, bin_dir, params, export_dir, log_dir, extra=(), external=False, sim_time=True,
                 netns=None):
        # external: the nodes run elsewhere (docker compose); start/stop are no-ops.
        # netns: node name -> network namespace to start it in (`ip netns exec`, which execs:
        # the process is the node itself, so signals reach it).
        self.external = external
        self.netns = dict(netns or {})
        self.bin_dir, self.params, self.log_dir = Path(bin_dir), params, Path(log_dir)
        self.dem = str(Path(export_dir) / "terrain.tif")
        self.extra = dict(extra)  # node name -> extra arguments
        self.sim_time = sim_time
        self.procs, self.starts = {}, {}

    def start(self, name):
        if self.external:
            return
        self.starts[name] = self.starts.get(name, 0) + 1
        log = open(self.log_dir / f"{name}.{self.starts[name]}.log", "w")
        cmd = [str(self.bin_dir / name), "--ros-args", "--params-file", self.params,
               "-p", f"use_sim_time:={'true' if self.sim_time else 'false'}", "-p", f"dem:={self.dem}"] + list(self.extra.get(name, ()))
        if name in self.netns:
            cmd = ["ip", "netns", "exec", self.netns[name]] + cmd
        self.procs[name] = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT)
    def kill9(self, name):
        """SIGKILL: no shutdown code runs (a crash or a power loss)."""
        p = self.procs.pop(name, None)
        if p is not None:
            p.kill()
            p.wait()

    def stop(self, name):
        p = self.procs.pop(name, None)
        if p is None:
            return None
        p.send_signal(signal.SIGINT)
        try:
            return p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()
            return p.wait()

    def alive(self, name):
        if self.external:
            return True
        p = self.procs.get(name)
        return p is not None and p.poll() is None

    def stop_all(self):
        return {n: self.stop(n) for n in list(self.procs)}

    def report(self, lines=6):
        """Each started node: running or its exit code, and the last lines of its current log
        (for a timeout's message: tells a node that died or never planned from a harness that
        never discovered it)."""
        out = []
        for name, p in self.procs.items():
            state = "running" if p.poll() is None else f"exited {p.returncode}"
            log = self.log_dir / f"{name}.{self.starts.get(name, 1)}.log"
            try:
                tail = log.read_text(errors="replace").splitlines()[-lines:]
            except OSError as e:
                tail = [f"(log unreadable: {e})"]
            out.append(f"--- {name} ({state}), {log}:\n" + "\n".join("    " + ln for ln in tail))
        return "\n".join(out)


# A topic only that node publishes: the rclpy graph lists its publisher once DDS discovery
# between the node's participant and the harness's has completed.
MARKER_TOPIC = {
    "global_planner_node": "reference_path",
    "mpc_node": "mpc_status",
    "mavlink_bridge": "bridge_status",
}
# Every restart made by start_discovered (printed, and reported by the cases).
DISCOVERY_RETRIES = []


def undiscovered(h, names):
    """The nodes of `names` whose marker publisher the harness has not discovered."""
    return [n for n in names if h.count_publishers(MARKER_TOPIC[n]) == 0]


# What the MPC's status says when an input has never arrived (src/ros/mpc_core.rs and
# src/bin/mpc_node.rs), by the topic that carries it.
MPC_MISSING = {"/clock": "/clock", "odom": "no UAV state yet", "reference_path": "no reference path yet",
               "radar_tracks": "no radar tracks received"}


def mpc_missing(diag):
    """The inputs the MPC's diagnostics message says it has never received: before its first
    update ("waiting for ..."), or in the reason of an update made without them."""
    if not diag:
        return []
    waiting = diag.split("waiting for", 1)[1] if "waiting for" in diag else ""
    return [topic for topic, said in MPC_MISSING.items()
            if (topic in waiting) or (said in diag and said != topic)]


def start_discovered(h, procs, names, timeout=30.0, feed=None):
    """Starts `names` and waits until the harness has discovered each node's endpoints (its
    MARKER_TOPIC publisher in the rclpy graph). A node still undiscovered after `timeout` s is
    restarted once: between RustDDS and Fast DDS on one loopback, a participant's endpoint
    announcements occasionally never reach the peer (the harness then sees some nodes and not
    others for minutes; docs/PERFORMANCE.md, session 15). The restart is printed and recorded in
    DISCOVERY_RETRIES; a node undiscovered twice fails the case. `feed()` runs while waiting."""
    for n in names:
        procs.start(n)
    if procs.external:
        return
    for attempt in (1, 2):
        end = time.monotonic() + timeout
        while undiscovered(h, names) and time.monotonic() < end:
            if feed is not None:
                feed()
            h.spin_for(0.2)
        missing = undiscovered(h, names)
        if not missing:
            return
        if attempt == 2:
            report = procs.report()
            procs.stop_all()  # raised before the case's own cleanup: stop the nodes here
            raise AssertionError(f"DDS discovery: the harness never discovered {missing} "
                                 f"(after a restart)\n{report}")
        msg = (f"DDS discovery: {missing} not discovered by the harness after {timeout:.0f} s "
               f"(discovered: {[n for n in names if n not in missing]}); restarting {missing} once")
        print(f"  RETRY: {msg}", flush=True)
        DISCOVERY_RETRIES.append(msg)
        for n in missing:
            procs.stop(n)
            procs.start(n)


class Recorder:
    """Everything the harness publishes and receives, in order, for the bag and the checks."""

    def __init__(self):
        self.rows = []  # (topic, msgtype, t_ns, message)
        self.count = {}

    def add(self, topic, msgtype, msg, t_ns):
        self.rows.append((topic, msgtype, t_ns, msg))
        self.count[topic] = self.count.get(topic, 0) + 1


class Harness(Node):
    def __init__(self, world, rec):
        super().__init__("risk_guidance_harness")
        self.w, self.rec = world, rec
        self.pub_clock = self.create_publisher(Clock, "/clock", 10)
        self.pub_odom = self.create_publisher(Odometry, "odom", 10)
        self.pub_tracks = self.create_publisher(RadarTrackArray, "radar_tracks", 10)
        self.pub_goal = self.create_publisher(PoseStamped, "goal_pose", LATCHED)
        self.pub_goal_volatile = self.create_publisher(PoseStamped, "goal_pose", 10)
        self.refs, self.cmds, self.pstat, self.mstat = [], [], [], []
        self.create_subscription(ReferencePath, "reference_path", self._cb(self.refs, "/reference_path", "risk_guidance_msgs/msg/ReferencePath"), LATCHED)
        self.create_subscription(GuidanceCommand, "guidance_command", self._cb(self.cmds, "/guidance_command", "risk_guidance_msgs/msg/GuidanceCommand"), RELIABLE)
        self.create_subscription(PlanStatus, "plan_status", self._cb(self.pstat, "/plan_status", "risk_guidance_msgs/msg/PlanStatus"), RELIABLE)
        self.create_subscription(MpcStatus, "mpc_status", self._cb(self.mstat, "/mpc_status", "risk_guidance_msgs/msg/MpcStatus"), RELIABLE)
        self.twists = []
        self.create_subscription(TwistStamped, "cmd_vel", self._cb(self.twists, "/cmd_vel", "geometry_msgs/msg/TwistStamped"), RELIABLE)
        self.wall_of = {}  # id(msg) -> wall receive time
        # /rosout goes into the bag too, as `ros2 bag record -a` would have it: replay reads
        # the nodes' restarts from it.
        self.logs = []
        self.create_subscription(Log, "/rosout", self._cb(self.logs, "/rosout", "rcl_interfaces/msg/Log"),
                                 QoSProfile(depth=1000, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                                            reliability=ReliabilityPolicy.RELIABLE))
        # The mission goal is re-sent every goal_repeat_s wall seconds (None: once), as a
        # ground station does: the planner's goal reader is volatile by default, so a goal
        # sent before discovery, or before a restart, would otherwise be lost. The planner
        # ignores a repeat of its current goal.
        self.goal_xy, self.goal_repeat_s, self._goal_wall = None, 1.0, 0.0

    def _cb(self, store, topic, msgtype):
        def f(m):
            store.append(m)
            self.wall_of[id(m)] = time.monotonic()
            self.rec.add(topic, msgtype, m, self.t_ns)
        return f

    t_ns = 0

    def publish(self, pub, topic, msgtype, msg):
        pub.publish(msg)
        self.rec.add(topic, msgtype, msg, self.t_ns)

    def clock(self, t):
        if self.goal_xy and self.goal_repeat_s and time.monotonic() - self._goal_wall > self.goal_repeat_s:
            self.goal(*self.goal_xy)
        self.t_ns = int(round(t * 1e9))
        self.publish(self.pub_clock, "/clock", "rosgraph_msgs/msg/Clock", Clock(clock=stamp(t)))

    def odom(self, t, uav, yaw_rate, climb, speed):
        o = Odometry()
        o.header.stamp, o.header.frame_id, o.child_frame_id = stamp(t), "map", "base_link"
        o.pose.pose.position.x, o.pose.pose.position.y, o.pose.pose.position.z = uav.x, uav.y, uav.h
        o.pose.pose.orientation.z, o.pose.pose.orientation.w = math.sin(uav.yaw / 2), math.cos(uav.yaw / 2)
        o.twist.twist.linear.x, o.twist.twist.linear.z, o.twist.twist.angular.z = speed, climb, yaw_rate
        self.publish(self.pub_odom, "/odom", "nav_msgs/msg/Odometry", o)

    def tracks(self, t, radars, extra=()):
        a = RadarTrackArray()
        a.header.stamp, a.header.frame_id = stamp(t), "map"
        for p in radars:
            (x, y), (vx, vy) = p.state(t)
            tr = RadarTrack(id=p.id, stamp=stamp(t), antenna_height_agl_m=p.antenna)
            tr.position.x, tr.position.y, tr.velocity.x, tr.velocity.y = x, y, vx, vy
            a.tracks.append(tr)
        a.tracks.extend(extra)
        self.publish(self.pub_tracks, "/radar_tracks", "risk_guidance_msgs/msg/RadarTrackArray", a)

    def goal(self, x, y, latched=True):
        if latched:
            self.goal_xy, self._goal_wall = (x, y), time.monotonic()
        g = PoseStamped()
        g.header.frame_id = "map"
        g.pose.position.x, g.pose.position.y = x, y
        g.pose.orientation.w = 1.0
        self.publish(self.pub_goal if latched else self.pub_goal_volatile, "/goal_pose",
                     "geometry_msgs/msg/PoseStamped", g)

    def spin_for(self, wall_s):
        end = time.monotonic() + wall_s
        while True:
            rclpy.spin_once(self, timeout_sec=max(0.0, min(0.005, end - time.monotonic())))
            if time.monotonic() >= end:
                return


def radars_of(world):
    return [Patrol(r["id"], r["route"], r["speed_m_s"], r["mode"], r["start_offset_m"], r["antenna_agl_m"])
            for r in world.sc["radars"]]


class Flight:
    """One closed-loop flight; `events` maps a sim time to an action run once."""

    def __init__(self, h, world, procs, radars, rate, dt=0.1, hold_timeout=40.0):
        self.h, self.w, self.procs, self.radars = h, world, procs, radars
        self.rate, self.dt, self.hold_timeout = rate, dt, hold_timeout
        s = world.sc["start"]
        self.uav = Uav(world, s["x_m"], s["y_m"], s["h_asl_m"], s["yaw_rad"])
        self.t = 0.0
        self.samples = []  # (t, x, y, h, yaw)
        self.truth = []    # radar positions per sample [(x, y, antenna)]
        self.cmd = None
        self.cmd_stamps = []
        self.holds = []    # wall seconds spent waiting per command
        self.extra_tracks = []
        self.events = []
        self.on_step = None  # called with the flight at every step and while the clock is held

    def radar_positions(self, t):
        return [(*p.state(t)[0], p.antenna) for p in self.radars]

    def publish_world(self, tracks):
        # State and tracks first, then the clock that makes them current.
        c = self.cmd
        self.h.t_ns = int(round(self.t * 1e9))
        self.h.odom(self.t, self.uav, c.heading_rate_rad_s if c else 0.0, c.climb_rate_m_s if c else 0.0,
                    self.w.uav["speed_mps"])
        if tracks:
            self.h.tracks(self.t, self.radars, self.extra_tracks)
        self.h.clock(self.t)

    def wait_for(self, pred, timeout, what, tracks_every=0.5):
        """Holds the clock (republishing clock, state and tracks) until pred() or timeout."""
        t0 = last = last_tracks = time.monotonic()
        while not pred():
            if self.on_step:
                self.on_step(self)
            if time.monotonic() - t0 > timeout:
                raise AssertionError(f"timed out after {timeout} s waiting for {what} at t={self.t:.1f}")
            self.h.spin_for(0.02)
            now = time.monotonic()
            if now - last > 0.1:
                tracks = now - last_tracks > tracks_every
                self.publish_world(tracks=tracks)
                last = now
                if tracks:
                    last_tracks = now
        return time.monotonic() - t0

    def first_update(self, timeout=40.0):
        """Holds t = 0 until the MPC's first command from all its inputs (its MpcStatus names
        none missing). An MPC that, after `timeout` s, has made no update (no /clock) or updated
        without an input the harness or the planner is publishing (odom, radar_tracks,
        reference_path: a DDS match between two participants that never formed, as
        start_discovered handles for the harness's own view) is restarted once, printed and
        recorded in DISCOVERY_RETRIES; the same twice fails the case."""
        h = self.h

        def ok():
            return bool(h.cmds) and bool(h.mstat) and not mpc_missing(h.mstat[-1].reason)

        for attempt in (1, 2):
            try:
                self.wait_for(ok, timeout, "the MPC's first command from all its inputs", tracks_every=0.3)
                return
            except AssertionError as e:
                said = h.mstat[-1].reason if h.mstat else "no MpcStatus (no update)"
                if attempt == 2 or self.procs.external:
                    raise AssertionError(f"{e}; the MPC's last status: {said!r}\n{self.procs.report()}") from None
                msg = (f"the MPC made no update from all its inputs in {timeout:.0f} s (last status: "
                       f"{said!r}); restarting mpc_node once")
                print(f"  RETRY: {msg}", flush=True)
                DISCOVERY_RETRIES.append(msg)
                self.procs.stop("mpc_node")
                h.mstat.clear()
                self.procs.start("mpc_node")

    def set_rate(self, rate):
        """Changes the real-time factor from the current sim time on (no catching up)."""
        now = time.monotonic()
        self._wall0 = now - self.t / rate
        self.rate = rate

    def run(self, t_max, goal_radius):
        h, w = self.h, self.w
        g = w.sc["goal"]
        period = w.sc["control_period_s"]
        self.publish_world(tracks=True)
        h.goal(g["x_m"], g["y_m"])
        self.first_plan_wait_s = self.wait_for(lambda: len(h.refs) > 0, 120, "the first reference path",
                                               tracks_every=0.3)
        self.first_ref_wall = time.monotonic()
        self.first_update()
        next_track_t = 0.0
        self._wall0 = start_wall = time.monotonic()
        reached = False
        while self.t < t_max:
            if self.on_step:
                self.on_step(self)
            for ev in list(self.events):
                if self.t >= ev[0]:
                    self.events.remove(ev)
                    ev[1](self)
            # Lockstep: the next command is due one period after the last one.
            last_stamp = secs(h.cmds[-1].stamp) if h.cmds else None
            if last_stamp is None or self.t >= last_stamp + period - 1e-6:
                n = len(h.cmds)
                held = self.wait_for(
                    lambda: len(h.cmds) > n and secs(h.cmds[-1].stamp) >= self.t - period + 1e-6,
                    self.hold_timeout, "a guidance command")
                self.holds.append(held)
                # The clock was held: keep the real-time factor from here on instead of
                # catching up (which would run the nodes far faster than `rate`).
                self._wall0 += held
            if h.cmds and (self.cmd is None or h.cmds[-1] is not self.cmd):
                self.cmd = h.cmds[-1]
                self.cmd_stamps.append(secs(self.cmd.stamp))
            c = self.cmd
            self.uav.step(c.heading_rate_rad_s, c.climb_rate_m_s, c.ground_speed_m_s, self.dt)
            self.t = round(self.t + self.dt, 6)
            self.samples.append((self.t, self.uav.x, self.uav.y, self.uav.h, self.uav.yaw))
            self.truth.append(self.radar_positions(self.t))
            pub_tracks = self.t >= next_track_t
            if pub_tracks:
                next_track_t = self.t + 1.0
            self.publish_world(tracks=pub_tracks)
            # Real-time factor: sim dt per wall dt / rate (never faster than the nodes allow).
            target = self._wall0 + self.t / self.rate
            h.spin_for(max(0.0, target - time.monotonic()))
            if math.hypot(self.uav.x - g["x_m"], self.uav.y - g["y_m"]) <= goal_radius:
                reached = True
                break
        self.wall_s = time.monotonic() - start_wall  # holds included
        self.reached = reached
        return reached


def score(world, flight):
    """The harness's own check over every flown sample (10 Hz): detection, and the AGL band
    with its own bilinear terrain (samples below h_min, above h_max, at or below the ground)."""
    exposed, los_s, worst, min_agl, max_agl = 0, 0.0, 0.0, 1e9, -1e9
    below, above, contact = 0, 0, 0
    u = world.uav
    dt = flight.dt
    for (t, x, y, hh, yaw), radars in zip(flight.samples, flight.truth):
        m, los = world.detection(x, y, hh, yaw, radars)
        worst = max(worst, m / world.eta)
        if m >= world.eta:
            exposed += 1
        if los:
            los_s += dt
        agl = hh - world.height(x, y)
        min_agl, max_agl = min(min_agl, agl), max(max_agl, agl)
        below += agl < u["h_min_agl_m"] - 1e-6
        above += agl > u["h_max_agl_m"] + 1e-6
        contact += agl <= 0.0
    d = dense(world, flight)
    return {"samples": len(flight.samples), "exposed_samples": exposed, "peak_metric_ratio": worst,
            "los_visible_s": round(los_s, 1), "min_agl_m": min_agl, "max_agl_m": max_agl,
            "below_h_min_samples": below, "above_h_max_samples": above, "terrain_contact_samples": contact,
            **d}


DENSE_SPACING_M = 5.0


def dense(world, flight):
    """The dense pass: between consecutive samples, points at most DENSE_SPACING_M apart
    (position and altitude linear, heading along the shorter way, radars where their patrols
    are at that instant), scored like the samples."""
    u = world.uav
    points, exposed, worst, min_agl, below = 0, 0, 0.0, 1e9, 0
    for (t0, x0, y0, h0, yaw0), (t1, x1, y1, h1, yaw1) in zip(flight.samples, flight.samples[1:]):
        n = max(1, math.ceil(math.hypot(x1 - x0, y1 - y0) / DENSE_SPACING_M))
        turn = (yaw1 - yaw0 + math.pi) % (2 * math.pi) - math.pi
        for k in range(1, n):
            f = k / n
            x, y, h = x0 + f * (x1 - x0), y0 + f * (y1 - y0), h0 + f * (h1 - h0)
            m, _ = world.detection(x, y, h, yaw0 + f * turn, flight.radar_positions(t0 + f * (t1 - t0)))
            points += 1
            worst = max(worst, m / world.eta)
            exposed += m >= world.eta
            agl = h - world.height(x, y)
            min_agl = min(min_agl, agl)
            below += agl < u["h_min_agl_m"] - 1e-6
    return {"dense_points": points, "dense_spacing_m": DENSE_SPACING_M, "dense_exposed_points": exposed,
            "dense_peak_metric_ratio": worst, "dense_min_agl_m": min_agl, "dense_below_h_min_points": below}


def route_margin(world, ref, radars_at):
    """Worst M/eta over a reference path's waypoints with sigma_max, radars at each ETA."""
    worst = 0.0
    for wp in ref.waypoints:
        m, _ = world.detection(wp.position.x, wp.position.y, wp.altitude_asl_m, None, radars_at(wp.eta_s))
        worst = max(worst, m / world.eta)
    return worst


def write_bag(path, rec, msg_dir):
    """rosbag2 MCAP bag (rosbags) of everything recorded; returns the count per topic."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    ts = get_typestore(Stores.ROS2_KILTED) if hasattr(Stores, "ROS2_KILTED") else get_typestore(Stores.LATEST)
    add = {}
    for f in sorted(Path(msg_dir).glob("*.msg")):
        add.update(get_types_from_msg(f.read_text(), f"risk_guidance_msgs/msg/{f.stem}"))
    ts.register(add)
    conns = {}
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as wr:
        for topic, msgtype, t_ns, msg in rec.rows:
            if topic not in conns:
                conns[topic] = wr.add_connection(topic, msgtype, typestore=ts)
            wr.write(conns[topic], t_ns, serialize_message(msg))
    return ts


def read_bag(path, ts):
    from rosbags.highlevel import AnyReader
    counts, first = {}, {}
    with AnyReader([Path(path)], default_typestore=ts) as rd:
        for conn, t_ns, raw in rd.messages():
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            if conn.topic not in first:
                first[conn.topic] = rd.deserialize(raw, conn.msgtype)
    return counts, first
