"""mavlink_bridge against a MAVLink peer written here with pymavlink (run inside a loopback-only
network namespace; tests/ros/run.sh does that).

The peer is an ArduPlane in GUIDED mode as far as this test needs one: it flies only the
MAVLink commands it receives (MAV_CMD_GUIDED_CHANGE_HEADING / _ALTITUDE / _SPEED as COMMAND_INT,
validated the way ArduPlane's GCS_MAVLink_Plane.cpp validates them, answered with COMMAND_ACK)
on the WGS84 ellipsoid (pyproj.Geod), and reports HEARTBEAT (1 Hz wall), GLOBAL_POSITION_INT and
ATTITUDE (10 Hz sim). Nothing of the Rust geodesy is used: map <-> WGS84 is pyproj with the
EPSG code and origin from the export's scenario.json.

Cases:
  flight  planner + MPC + bridge on the default scenario, lockstep with the MPC's period, at
          >= 5x real time: reaches the goal undetected (the harness's own check, world.py),
          odometry positions / courses / speeds agree with pyproj, every command acknowledged.
  link    the bridge alone, fed GuidanceCommands from here: link loss detected within the
          timeout and no setpoint sent while lost, recovery, a stale command stops the
          setpoints, a non-GUIDED mode is not commanded, a NaN command is rejected by name.
  px4     the bridge with autopilot px4: SET_POSITION_TARGET_GLOBAL_INT streamed at > 2 Hz
          (wall) in PX4's fixed-wing path form, the path being the commanded arc.
"""

import argparse
import json
import math
import os
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402
import pyproj  # noqa: E402
import rclpy  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.node import Node  # noqa: E402
from risk_guidance_msgs.msg import BridgeStatus, GuidanceCommand  # noqa: E402
from sensor_msgs.msg import NavSatFix  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402

from harness import (LATCHED, RELIABLE, Harness, NodeProcs, Recorder, radars_of, score, secs, stamp,  # noqa: E402
                     mpc_missing, undiscovered)
from world import World  # noqa: E402

ML = mavutil.mavlink
FAILURES = []
GUIDED = 15  # ArduPlane custom_mode


def check(cond, what):
    print(("  ok   " if cond else "  FAIL ") + what, flush=True)
    if not cond:
        FAILURES.append(what)


class Geo:
    """map <-> WGS84 with pyproj (the export's EPSG code and origin)."""

    def __init__(self, sc):
        g = sc["georef"]
        assert g["kind"] == "projected", g
        self.epsg, self.e0, self.n0 = g["epsg"], g["origin_easting_m"], g["origin_northing_m"]
        self.fwd = pyproj.Transformer.from_crs(4326, self.epsg, always_xy=True)
        self.inv = pyproj.Transformer.from_crs(self.epsg, 4326, always_xy=True)
        self.geod = pyproj.Geod(ellps="WGS84")

    def to_map(self, lat, lon):
        e, n = self.fwd.transform(lon, lat)
        return e - self.e0, n - self.n0

    def to_wgs84(self, x, y):
        lon, lat = self.inv.transform(x + self.e0, y + self.n0)
        return lat, lon

    def course_to_map(self, lat, lon, course_deg, dist=10.0):
        """(map yaw [rad], map metres per ground metre) of a true course, by moving `dist` m
        along the geodesic and projecting both ends."""
        lon1, lat1, _ = self.geod.fwd(lon, lat, course_deg, dist)
        x0, y0 = self.to_map(lat, lon)
        x1, y1 = self.to_map(lat1, lon1)
        return math.atan2(y1 - y0, x1 - x0), math.hypot(x1 - x0, y1 - y0) / dist

    def map_yaw_to_course(self, lat, lon, yaw):
        """Inverse of course_to_map's yaw, by bisection-free search: the course whose map yaw is
        `yaw` (the convergence is the difference at this point)."""
        c0 = (90.0 - math.degrees(yaw)) % 360.0
        y0, _ = self.course_to_map(lat, lon, c0)
        d = (y0 - yaw + math.pi) % (2 * math.pi) - math.pi
        return (c0 + math.degrees(d)) % 360.0


def wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


class ArduPlane:
    """GUIDED-mode aircraft: flies the targets of the GUIDED_CHANGE_* commands it accepted."""

    def __init__(self, geo, uav, lat, lon, alt, course_rad, speed, port, custom_mode=GUIDED,
                 autopilot=ML.MAV_AUTOPILOT_ARDUPILOTMEGA):
        self.geo, self.uav = geo, uav
        self.lat, self.lon, self.alt, self.course, self.speed = lat, lon, alt, course_rad, speed
        self.climb, self.turn = 0.0, 0.0
        self.course_target, self.accel = course_rad, 0.05
        self.alt_target, self.alt_rate = alt, 0.0
        self.custom_mode, self.autopilot = custom_mode, autopilot
        self.m = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=1,
                                            source_component=1, dialect="ardupilotmega")
        self.boot = time.monotonic()
        self.last_hb = -1e9
        self.silent = False
        self.counts = {"COMMAND_INT": 0, "heading": 0, "rejected": 0, "HEARTBEAT": 0,
                       "SET_POSITION_TARGET_GLOBAL_INT": 0}
        self.log = []  # (wall, type, msg)
        self.silent_log = []  # what arrived while silent
        self.headings = []  # param3 (acceleration limit) of every heading command, in order
        self.sent = []  # (lat_q, lon_q, alt, course_deg) of recent GLOBAL_POSITION_INT

    def ms(self):
        return int((time.monotonic() - self.boot) * 1000) & 0xFFFFFFFF

    def poll(self):
        """Sends the 1 Hz heartbeat and handles everything received."""
        now = time.monotonic()
        if not self.silent and now - self.last_hb >= 1.0:
            self.last_hb = now
            self.m.mav.heartbeat_send(ML.MAV_TYPE_FIXED_WING, self.autopilot,
                                      ML.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | ML.MAV_MODE_FLAG_GUIDED_ENABLED,
                                      self.custom_mode, ML.MAV_STATE_ACTIVE)
        while True:
            msg = self.m.recv_match(blocking=False)
            if msg is None:
                return
            t = msg.get_type()
            if t == "BAD_DATA":
                continue
            if self.silent:
                # The link is cut: what arrives is recorded, never answered.
                self.silent_log.append((now, t, msg))
                continue
            self.counts[t] = self.counts.get(t, 0) + 1
            self.log.append((now, t, msg))
            if t == "COMMAND_INT":
                self.on_command(msg)

    def on_command(self, c):
        """ArduPlane's checks (handle_command_int_guided_slew_commands), then the target."""
        res = ML.MAV_RESULT_ACCEPTED
        if self.custom_mode != GUIDED:
            res = ML.MAV_RESULT_FAILED
        elif c.command == ML.MAV_CMD_GUIDED_CHANGE_HEADING:
            self.counts["heading"] += 1
            self.headings.append(c.param3)
            if not (0.0 <= c.param2 < 360.0) or int(c.param1) != ML.HEADING_TYPE_COURSE_OVER_GROUND:
                res = ML.MAV_RESULT_DENIED
            else:
                self.course_target = math.radians(c.param2)
                self.accel = max(c.param3, 0.05)
        elif c.command == ML.MAV_CMD_GUIDED_CHANGE_ALTITUDE:
            if c.z in (0.0, -1.0) or c.frame != ML.MAV_FRAME_GLOBAL:
                res = ML.MAV_RESULT_DENIED
            else:
                self.alt_target = c.z
                self.alt_rate = 1000.0 if c.param3 == 0.0 else abs(c.param3)
        elif c.command == ML.MAV_CMD_GUIDED_CHANGE_SPEED:
            if int(c.param1) != ML.SPEED_TYPE_AIRSPEED or c.param2 <= 0:
                res = ML.MAV_RESULT_DENIED
            else:
                self.speed = c.param2
        else:
            res = ML.MAV_RESULT_UNSUPPORTED
        if res != ML.MAV_RESULT_ACCEPTED:
            self.counts["rejected"] += 1
        self.m.mav.command_ack_send(c.command, res)

    def step(self, dt):
        """Turns towards the target course at the rate the acceleration limit allows (no faster
        than the airframe's omega_max), slews the altitude at its rate (no faster than vz_max),
        and moves along the geodesic."""
        u = self.uav
        err = wrap(self.course_target - self.course)
        w = min(self.accel / max(self.speed, 1.0), u["omega_max_rad_s"])
        dpsi = max(-w * dt, min(w * dt, err))
        self.turn = dpsi / dt
        az = self.course + dpsi / 2.0
        lon1, lat1, _ = self.geo.geod.fwd(self.lon, self.lat, math.degrees(az), self.speed * dt)
        self.lat, self.lon = lat1, lon1
        self.course = (self.course + dpsi) % (2 * math.pi)
        rate = min(self.alt_rate, u["vz_max_mps"])
        dh = max(-rate * dt, min(rate * dt, self.alt_target - self.alt))
        self.climb = dh / dt
        self.alt += dh

    def telemetry(self):
        if self.silent:
            return
        lat_q, lon_q = int(round(self.lat * 1e7)), int(round(self.lon * 1e7))
        vn, ve = self.speed * math.cos(self.course), self.speed * math.sin(self.course)
        self.m.mav.global_position_int_send(self.ms(), lat_q, lon_q, int(round(self.alt * 1000)), 0,
                                            int(round(vn * 100)), int(round(ve * 100)),
                                            int(round(-self.climb * 100)),
                                            int(round(math.degrees(self.course) * 100)) % 36000)
        self.m.mav.attitude_send(self.ms(), 0.0, 0.0, wrap(self.course), 0.0, 0.0, self.turn)
        vq = (round(vn * 100) / 100, round(ve * 100) / 100)
        la, lo = lat_q * 1e-7, lon_q * 1e-7
        self.sent.append((la, lo, round(self.alt * 1000) / 1000,
                          math.degrees(math.atan2(vq[1], vq[0])) % 360.0, math.hypot(*vq),
                          self.geo.to_map(la, lo)))


class Probe(Node):
    """rclpy side of the bridge-only cases."""

    def __init__(self):
        super().__init__("risk_guidance_mavlink_probe")
        self.pub = self.create_publisher(GuidanceCommand, "guidance_command", RELIABLE)
        self.status, self.odom, self.origin = [], [], []
        self.create_subscription(BridgeStatus, "bridge_status", lambda m: self.status.append((time.monotonic(), m)), RELIABLE)
        self.create_subscription(Odometry, "odom", lambda m: self.odom.append(m), RELIABLE)
        self.create_subscription(NavSatFix, "map_origin", lambda m: self.origin.append(m), LATCHED)
        self.diags = []
        self.create_subscription(DiagnosticArray, "/diagnostics", lambda m: self.diags.extend(m.status), RELIABLE)

    def command(self, w, climb, v):
        c = GuidanceCommand(heading_rate_rad_s=float(w), climb_rate_m_s=float(climb), ground_speed_m_s=float(v),
                            feasible=True, mode=GuidanceCommand.MODE_NORMAL)
        self.pub.publish(c)

    def spin(self, wall_s, peer=None, telemetry=False):
        end = time.monotonic() + wall_s
        last = 0.0
        while time.monotonic() < end:
            rclpy.spin_once(self, timeout_sec=0.005)
            if peer:
                peer.poll()
                if telemetry and time.monotonic() - last >= 0.1:
                    last = time.monotonic()
                    peer.telemetry()


def wait_discovery(pr, ac, timeout=15.0):
    """Until the bridge subscribes to guidance_command (a command sent earlier is lost)."""
    t0 = time.monotonic()
    while pr.pub.get_subscription_count() < 1:
        if time.monotonic() - t0 > timeout:
            raise AssertionError("the bridge did not subscribe to guidance_command")
        pr.spin(0.1, ac, telemetry=True)


def start_point(world, geo):
    s = world.sc["start"]
    lat, lon = geo.to_wgs84(s["x_m"], s["y_m"])
    course = geo.map_yaw_to_course(lat, lon, s["yaw_rad"])
    return lat, lon, s["h_asl_m"], math.radians(course)


def check_origin_and_tiff(world, geo, export_dir, origin_msgs):
    import tifffile
    with tifffile.TiffFile(Path(export_dir) / world.sc["terrain_file"]) as t:
        keys = list(t.pages[0].tags["GeoKeyDirectoryTag"].value)
    entries = {keys[i]: keys[i + 3] for i in range(4, len(keys), 4)}
    check(entries.get(3072) == geo.epsg,
          f"terrain.tif carries the CRS's EPSG code (ProjectedCSTypeGeoKey {entries.get(3072)}, scenario.json {geo.epsg})")
    lat, lon = geo.to_wgs84(0.0, 0.0)
    o = origin_msgs[-1] if origin_msgs else None
    check(o is not None and abs(o.latitude - lat) < 1e-8 and abs(o.longitude - lon) < 1e-8
          and o.header.frame_id == "map",
          f"map_origin (latched NavSatFix) is pyproj's WGS84 position of the map origin "
          f"({o.latitude if o else None}, {o.longitude if o else None} vs {lat:.8f}, {lon:.8f})")
    sj = world.sc["georef"]["origin_wgs84_deg"]
    check(abs(sj[0] - lat) < 1e-8 and abs(sj[1] - lon) < 1e-8, "scenario.json's origin_wgs84_deg agrees with pyproj")


def geodesy_errors(geo, odoms, sent):
    """Each odometry against the nearest recently sent report, converted by pyproj."""
    errs = {"pos_m": [], "yaw_deg": [], "speed_m_s": []}
    for o in odoms:
        x, y = o.pose.pose.position.x, o.pose.pose.position.y
        best = None
        for (lat, lon, alt, course, v, (ex, ey)) in sent:
            d = math.hypot(ex - x, ey - y)
            if best is None or d < best[0]:
                best = (d, lat, lon, course, v)
        if best is None:
            continue
        d, lat, lon, course, v = best
        yaw_exp, k = geo.course_to_map(lat, lon, course)
        q = o.pose.pose.orientation
        yaw = math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))
        errs["pos_m"].append(d)
        errs["yaw_deg"].append(abs(math.degrees(wrap(yaw - yaw_exp))))
        errs["speed_m_s"].append(abs(o.twist.twist.linear.x - k * v))
    return errs


def mpc_diag(diags):
    """The MPC node's last /diagnostics message (None before any)."""
    msgs = [st.message for _, st in diags if st.name.startswith("mpc_node")]
    return msgs[-1] if msgs else None


def unmatched_inputs(diag, odom_flows):
    """The inputs the MPC says it has never received although their publishers are running and
    publishing: /clock and radar_tracks (the harness), reference_path (the planner, whose path
    the harness received), odom (the bridge, when the harness receives its odometry)."""
    flows = ["/clock", "radar_tracks", "reference_path"] + (["odom"] if odom_flows else [])
    return [i for i in mpc_missing(diag) if i in flows]


def case_flight(args, world, geo, out):
    print("== MAVLink end to end: planner + MPC + mavlink_bridge + pymavlink ArduPlane (GUIDED)", flush=True)
    rec = Recorder()
    h = Harness(world, rec)
    bs, odoms, origin = [], [], []
    h.create_subscription(BridgeStatus, "bridge_status", lambda m: bs.append(m), RELIABLE)
    h.create_subscription(Odometry, "odom", lambda m: odoms.append(m), RELIABLE)
    h.create_subscription(NavSatFix, "map_origin", lambda m: origin.append(m), LATCHED)
    diags = []  # (wall, DiagnosticStatus)
    h.create_subscription(DiagnosticArray, "/diagnostics",
                          lambda m: diags.extend((time.monotonic(), st) for st in m.status), RELIABLE)
    procs = NodeProcs(args.bin_dir, args.params, args.export, out,
                      extra={"mavlink_bridge": ["-p", "mavlink_url:=udpin:127.0.0.1:14550"]})
    for n in ("global_planner_node", "mpc_node", "mavlink_bridge"):
        procs.start(n)
    lat, lon, alt, course = start_point(world, geo)
    ac = ArduPlane(geo, world.uav, lat, lon, alt, course, world.uav["speed_mps"], 14550)
    radars = radars_of(world)
    period = world.sc["control_period_s"]
    g = world.sc["goal"]
    dt, t = 0.1, 0.0
    samples, truth, holds = [], [], []

    def pos():
        x, y = geo.to_map(ac.lat, ac.lon)
        yaw, _ = geo.course_to_map(ac.lat, ac.lon, math.degrees(ac.course))
        return x, y, ac.alt, yaw

    def publish(tracks):
        ac.telemetry()
        h.t_ns = int(round(t * 1e9))
        if tracks:
            h.tracks(t, radars)
        h.clock(t)

    def hold(pred, timeout, what):
        t0 = last = time.monotonic()
        while not pred():
            if time.monotonic() - t0 > timeout:
                raise AssertionError(
                    f"timed out after {timeout} s waiting for {what} at t={t:.1f} ({len(h.cmds)} commands, last "
                    f"stamped {secs(h.cmds[-1].stamp) if h.cmds else None}, {ac.counts['heading']} heading commands, "
                    f"bridge: {bs[-1].reason if bs else None!r}); DDS matches seen by the harness: "
                    f"{h.count_publishers('bridge_status')} bridge_status, "
                    f"{h.count_publishers('reference_path')} reference_path, "
                    f"{h.count_publishers('/diagnostics')} /diagnostics publishers, "
                    f"{h.pub_goal.get_subscription_count()} goal subscribers\n{procs.report()}")
            h.spin_for(0.01)
            ac.poll()
            if time.monotonic() - last > 0.1:
                last = time.monotonic()
                publish(tracks=True)
        return time.monotonic() - t0

    reached = False
    startup_retries = []
    t_start = time.monotonic()
    try:
        publish(tracks=True)
        h.goal(g["x_m"], g["y_m"])
        for attempt in (1, 2):
            try:
                hold(lambda: len(h.refs) > 0 and any(s.link == BridgeStatus.LINK_UP for s in bs), 120,
                     "the first reference path and the bridge's link")
                try:
                    hold(lambda: len(h.cmds) > 0 and mpc_diag(diags) and not mpc_missing(mpc_diag(diags)),
                         40.0, "the first guidance command from an MPC with all its inputs")
                except AssertionError as e:
                    raise AssertionError(f"{e}\nthe MPC's last diagnostics: {mpc_diag(diags)!r}") from None
                break
            except AssertionError as e:
                # Once, and only for a DDS match that never formed on this loopback: the harness
                # has not discovered every node (each one's marker publisher,
                # harness.MARKER_TOPIC), or the MPC reports, before its first update, that it
                # is still waiting for an input another participant publishes (/clock and
                # radar_tracks: the harness; odom: the bridge, whose odometry the harness
                # receives). Which the ROS tests check elsewhere; anything else is this case's
                # failure. The first attempt's node logs stay (*.1.log) and the retry is printed
                # and reported.
                missing = undiscovered(h, ("global_planner_node", "mpc_node", "mavlink_bridge"))
                unmatched = unmatched_inputs(mpc_diag(diags), bool(odoms))
                if attempt == 2 or not (missing or unmatched):
                    raise
                if unmatched:
                    missing = [f"mpc_node's {', '.join(unmatched)} reader"]
                print(f"  RETRY: {missing} not discovered; restarting the three nodes once. {e}", flush=True)
                startup_retries.append(str(e))
                procs.stop_all()
                for n in ("global_planner_node", "mpc_node", "mavlink_bridge"):
                    procs.start(n)
                t_start, ac.counts["HEARTBEAT"] = time.monotonic(), 0
        wall0 = time.monotonic()
        consumed = [0]  # heading COMMAND_INTs matched to GuidanceCommands so far

        def delivered(c):
            """The heading COMMAND_INT that carries command `c` has reached the aircraft (matched
            in order by its acceleration limit v |omega|, as the bridge forms it)."""
            want = c.ground_speed_m_s * abs(c.heading_rate_rad_s)
            for i in range(consumed[0], len(ac.headings)):
                if abs(ac.headings[i] - want) <= 1e-3 * max(1.0, want):
                    consumed[0] = i + 1
                    return True
            return False

        while t < 900.0:
            last = h.cmds[-1] if h.cmds else None
            if last is None or t >= secs(last.stamp) + period - 1e-6:
                n = len(h.cmds)
                held = hold(lambda: len(h.cmds) > n and secs(h.cmds[-1].stamp) >= t - period + 1e-6,
                            40.0, "a guidance command")
                holds.append(held + hold(lambda: delivered(h.cmds[-1]), 40.0, "its COMMAND_INT over MAVLink"))
                wall0 += holds[-1]
            ac.step(dt)
            t = round(t + dt, 6)
            x, y, hh, yaw = pos()
            samples.append((t, x, y, hh, yaw))
            truth.append([(*p.state(t)[0], p.antenna) for p in radars])
            publish(tracks=abs(t - round(t)) < 1e-6)
            ac.poll()
            h.spin_for(max(0.0, wall0 + t / args.rate - time.monotonic()))
            if math.hypot(x - g["x_m"], y - g["y_m"]) <= world.sc["goal_radius_m"]:
                reached = True
                break
    finally:
        h.spin_for(0.5)
        alive = {n: procs.alive(n) for n in ("global_planner_node", "mpc_node", "mavlink_bridge")}
        codes = procs.stop_all()
    wall = time.monotonic() - wall0 if samples else 0.0

    class F:
        pass
    f = F()
    f.samples, f.truth, f.dt = samples, truth, dt
    f.radar_positions = lambda tt: [(*p.state(tt)[0], p.antenna) for p in radars]
    s = score(world, f)
    rtf = t / wall if wall > 0 else 0.0
    print(f"  flown {t:.1f} s sim in {wall:.1f} s wall ({rtf:.1f}x real time), {len(h.cmds)} commands, "
          f"{ac.counts['COMMAND_INT']} COMMAND_INT, {ac.counts['HEARTBEAT']} bridge heartbeats", flush=True)
    check(reached, f"the MAVLink-flown aircraft reached the goal (t = {t:.1f} s)")
    check(s["exposed_samples"] == 0 and s["dense_exposed_points"] == 0,
          f"no flown sample or dense point detected by the harness's own check ({s['samples']} samples, "
          f"{s['dense_points']} dense points, peak M/eta {s['peak_metric_ratio']:.3f})")
    check(s["terrain_contact_samples"] == 0 and s["below_h_min_samples"] == 0,
          f"no sample below h_min or at the ground (lowest AGL {s['min_agl_m']:.1f} m)")
    check(rtf >= 5.0, f"ran at >= 5x real time ({rtf:.1f}x)")
    check(ac.counts["rejected"] == 0 and ac.counts["COMMAND_INT"] >= 3 * len(holds),
          f"every GUIDED command well-formed for ArduPlane ({ac.counts['COMMAND_INT']} COMMAND_INT, "
          f"{ac.counts['rejected']} refused, {len(holds)} control periods)")
    last = bs[-1] if bs else None
    check(last is not None and last.acks_rejected == 0 and last.acks_accepted >= 3 * (len(holds) - 1),
          f"the bridge counted the acknowledgements ({last.acks_accepted if last else None} accepted)")
    wall_s = time.monotonic() - t_start
    check(ac.counts["HEARTBEAT"] >= 0.6 * wall_s,
          f"the bridge's heartbeat arrived at about 1 Hz ({ac.counts['HEARTBEAT']} in {wall_s:.0f} s)")
    errs = geodesy_errors(geo, odoms[-400:], ac.sent) if odoms else {"pos_m": [1e9], "yaw_deg": [1e9], "speed_m_s": [1e9]}
    check(len(odoms) > 0 and max(errs["pos_m"]) < 0.05 and max(errs["yaw_deg"]) < 0.02 and max(errs["speed_m_s"]) < 0.02,
          f"odometry = pyproj's map position, course and speed of the reports "
          f"(max {max(errs['pos_m']):.4f} m, {max(errs['yaw_deg']):.5f} deg, {max(errs['speed_m_s']):.4f} m/s over "
          f"{len(errs['pos_m'])} messages)")
    check_origin_and_tiff(world, geo, args.export, origin)
    by_node = {}
    for w, st in diags:
        by_node.setdefault(st.name.split(":")[0], []).append((w, st))
    rates = {n: len(v) / max(1e-9, v[-1][0] - v[0][0]) for n, v in by_node.items() if len(v) > 1}
    check(set(by_node) >= {"global_planner_node", "mpc_node", "mavlink_bridge"}
          and all(0.7 <= r <= 1.3 for r in rates.values()),
          f"/diagnostics from all three nodes at about 1 Hz ({ {n: round(r, 2) for n, r in rates.items()} })")
    mpc_ok = [st for _, st in by_node.get("mpc_node", []) if st.level == DiagnosticStatus.OK]
    keys = {kv.key for st in mpc_ok for kv in st.values}
    check(len(mpc_ok) > 0 and {"solve_time_ms", "feasible_ratio", "state_age_s", "oldest_track_age_s", "mode"} <= keys,
          f"the MPC's diagnostics report solve time, feasible ratio, input ages and mode ({len(mpc_ok)} OK statuses)")
    br = [st for _, st in by_node.get("mavlink_bridge", [])]
    check(any(st.level == DiagnosticStatus.OK and any(kv.key == "link" and kv.value == "up" for kv in st.values)
              for st in br), "the bridge's diagnostics say OK, link up while commanding")
    pl = [st for _, st in by_node.get("global_planner_node", [])]
    check(any(st.level == DiagnosticStatus.OK and st.message == "path planned" for st in pl),
          "the planner's diagnostics say OK after its plan")
    check(all(alive.values()), f"all three nodes kept running ({alive})")
    return {"startup_retries": startup_retries, "reached": reached, "sim_time_s": t, "wall_s": round(wall, 2), "real_time_factor": round(rtf, 1),
            "score": s, "command_int": ac.counts["COMMAND_INT"], "lockstep_hold_wall_s":
            {"median": statistics.median(holds) if holds else None, "max": max(holds) if holds else None},
            "geodesy_max": {k: max(v) for k, v in errs.items()}, "exit_codes": codes}


def bridge_procs(args, out, port, extra=()):
    p = NodeProcs(args.bin_dir, args.params, args.export, out, sim_time=False,
                  extra={"mavlink_bridge": ["-p", f"mavlink_url:=udpin:127.0.0.1:{port}", *extra]})
    p.start("mavlink_bridge")
    return p


def case_link(args, world, geo, out):
    print("== MAVLink link: loss, recovery, stale command, wrong mode, NaN command", flush=True)
    pr = Probe()
    procs = bridge_procs(args, out, 14551, ["-p", "command_timeout_s:=2.0", "-p", "link_timeout_s:=3.0"])
    lat, lon, alt, course = start_point(world, geo)
    ac = ArduPlane(geo, world.uav, lat, lon, alt, course, world.uav["speed_mps"], 14551)
    res = {}
    try:
        wait_discovery(pr, ac)
        pr.spin(1.0, ac, telemetry=True)
        up = [m for _, m in pr.status if m.link == BridgeStatus.LINK_UP]
        check(len(up) > 0, "link up on the autopilot's heartbeat")
        k = ac.counts["COMMAND_INT"]
        pr.command(0.05, 1.0, 200.0)
        pr.spin(1.0, ac, telemetry=True)
        check(ac.counts["COMMAND_INT"] - k == 3, f"one command -> 3 COMMAND_INT ({ac.counts['COMMAND_INT'] - k})")
        pr.command(float("nan"), 0.0, 200.0)
        pr.spin(0.5, ac, telemetry=True)
        check(any("guidance_command.heading_rate_rad_s = NaN" in m.reason for _, m in pr.status),
              "a NaN command rejected, the field named in BridgeStatus")
        # Link cut: the peer falls silent (no heartbeat, no telemetry, nothing handled).
        ac.silent = True
        cut = ac.last_hb
        pr.status.clear()
        pr.diags.clear()
        pr.spin(4.5, ac)
        check(any(st.level == DiagnosticStatus.ERROR and "link lost" in st.message for st in pr.diags),
              "/diagnostics: ERROR with the link lost")
        lost = [(w, m) for w, m in pr.status if m.link == BridgeStatus.LINK_LOST]
        detect = lost[0][0] - cut if lost else None
        check(lost and 3.0 <= detect <= 4.3 and "link lost" in lost[0][1].reason and lost[0][1].link_losses == 1,
              f"link loss reported {detect if detect is None else round(detect, 2)} s after the last heartbeat "
              f"(timeout 3 s): {lost[0][1].reason if lost else None!r}")
        pr.command(0.02, 0.0, 200.0)
        pr.spin(1.0, ac)
        ac.silent = False
        t_back = time.monotonic()
        sent_while_lost = len([x for x in ac.silent_log
                               if x[1] == "COMMAND_INT" and lost and x[0] >= lost[0][0]])
        last_lost = [m for _, m in pr.status if m.link == BridgeStatus.LINK_LOST]
        check(sent_while_lost == 0 and last_lost and not last_lost[-1].commanding,
              f"no setpoint sent while the link is lost ({sent_while_lost}), BridgeStatus commanding = false")
        pr.status.clear()
        pr.spin(1.5, ac, telemetry=True)
        up = [(w, m) for w, m in pr.status if m.link == BridgeStatus.LINK_UP]
        rec_s = up[0][0] - t_back if up else None
        check(up and rec_s < 1.5, f"link up again {rec_s if rec_s is None else round(rec_s, 2)} s after heartbeats resumed")
        k = ac.counts["COMMAND_INT"]
        pr.command(0.02, 0.0, 200.0)
        pr.spin(0.8, ac, telemetry=True)
        check(ac.counts["COMMAND_INT"] - k == 3, "commanding again after the recovery")
        # A stale command: none for longer than command_timeout_s (2 s).
        pr.status.clear()
        pr.spin(3.0, ac, telemetry=True)
        st = [m for _, m in pr.status]
        check(st and not st[-1].commanding and "setpoints stopped" in st[-1].reason,
              f"a command older than command_timeout_s stops the setpoints: {st[-1].reason if st else None!r}")
        # Not in GUIDED (RTL = 11): commands are not sent.
        ac.custom_mode = 11
        ac.last_hb = -1e9
        pr.spin(1.2, ac, telemetry=True)
        k = ac.counts["COMMAND_INT"]
        pr.command(0.02, 0.0, 200.0)
        pr.spin(1.0, ac, telemetry=True)
        st = [m for _, m in pr.status]
        check(ac.counts["COMMAND_INT"] == k and st and "not in GUIDED" in st[-1].reason,
              f"no setpoint outside GUIDED: {st[-1].reason if st else None!r}")
        ac.custom_mode = GUIDED
        # A report without a fix is refused by name.
        ac.m.mav.global_position_int_send(ac.ms(), 0, 0, 0, 0, 0, 0, 0, 0)
        pr.spin(0.5, ac)
        check(any("no position fix" in m.reason for _, m in pr.status),
              "GLOBAL_POSITION_INT without a fix refused, named in BridgeStatus")
        res = {"loss_detected_after_s": round(detect, 3) if detect else None,
               "recovered_after_s": round(rec_s, 3) if rec_s else None}
    finally:
        code = procs.stop_all()
        pr.destroy_node()
    check(code.get("mavlink_bridge") == 0, f"the bridge stopped cleanly on SIGINT ({code})")
    return res


def case_px4(args, world, geo, out):
    print("== MAVLink PX4 option: SET_POSITION_TARGET_GLOBAL_INT stream", flush=True)
    pr = Probe()
    procs = bridge_procs(args, out, 14552, ["-p", "autopilot:=px4"])
    lat, lon, alt, course = start_point(world, geo)
    ac = ArduPlane(geo, world.uav, lat, lon, alt, course, world.uav["speed_mps"], 14552,
                   custom_mode=6 << 16, autopilot=ML.MAV_AUTOPILOT_PX4)
    res = {}
    try:
        wait_discovery(pr, ac)
        pr.spin(1.0, ac, telemetry=True)
        w, climb, v = -0.08, 3.0, 200.0
        pr.command(w, climb, v)
        pr.spin(0.3, ac, telemetry=True)
        t0 = time.monotonic()
        k = ac.counts.get("SET_POSITION_TARGET_GLOBAL_INT", 0)
        pr.spin(2.0, ac, telemetry=True)
        n = ac.counts.get("SET_POSITION_TARGET_GLOBAL_INT", 0) - k
        rate = n / (time.monotonic() - t0)
        check(rate > 2.0, f"setpoints streamed at > 2 Hz wall ({rate:.1f} Hz)")
        tgts = [m for (_, ty, m) in ac.log if ty == "SET_POSITION_TARGET_GLOBAL_INT"]
        last = tgts[-1]
        # PX4's fixed-wing path form: position + horizontal velocity + acceleration used;
        # vz, az, yaw, yaw rate ignored; MAV_FRAME_GLOBAL_INT.
        check(last.type_mask == 32 | 256 | 1024 | 2048 and last.coordinate_frame == ML.MAV_FRAME_GLOBAL_INT,
              f"path type_mask, MAV_FRAME_GLOBAL_INT ({last.type_mask}, frame {last.coordinate_frame})")
        # Against the report the bridge last saw (the peer does not move here): the path starts
        # at the aircraft, tangent to its course, curvature |omega| / v towards the turn's
        # centre, altitude after the 4.5 s look-ahead.
        la, lo, al, crs, vv, _ = ac.sent[-1]
        c = math.radians(crs)
        v_err = math.hypot(last.vx - v * math.cos(c), last.vy - v * math.sin(c))
        a_exp = (v * w * math.sin(c), -v * w * math.cos(c))
        a_err = math.hypot(last.afx - a_exp[0], last.afy - a_exp[1])
        # The centre of a clockwise (omega < 0) turn is to the right of the course.
        right = (math.cos(c + math.pi / 2), math.sin(c + math.pi / 2))
        towards_centre = (last.afx * right[0] + last.afy * right[1]) * (1 if w < 0 else -1) > 0
        p_err = max(abs(last.lat_int - round(la * 1e7)), abs(last.lon_int - round(lo * 1e7)))
        alt_err = abs(last.alt - (al + climb * 4.5))
        check(p_err <= 1 and v_err < 1e-3 and a_err < 1e-3 and towards_centre and alt_err < 0.01,
              f"the path is the commanded arc: at the aircraft ({p_err} e-7 deg), tangent ({v_err:.2e} m/s), "
              f"curvature v|omega| towards the centre ({a_err:.2e} m/s^2), altitude after 4.5 s ({alt_err:.4f} m)")
        res = {"stream_hz": round(rate, 2), "velocity_error_m_s": v_err, "acceleration_error_m_s2": a_err}
    finally:
        code = procs.stop_all()
        pr.destroy_node()
    check(code.get("mavlink_bridge") == 0, f"the PX4 bridge stopped cleanly ({code})")
    return res


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin-dir", required=True)
    ap.add_argument("--params", required=True)
    ap.add_argument("--export", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--rate", type=float, default=10.0)
    ap.add_argument("--case", default="all", choices=["all", "flight", "link", "px4"])
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    world = World(args.export)
    geo = Geo(world.sc)
    rclpy.init()
    report = {}
    try:
        if args.case in ("all", "link"):
            report["link"] = case_link(args, world, geo, out)
        if args.case in ("all", "px4"):
            report["px4"] = case_px4(args, world, geo, out)
        if args.case in ("all", "flight"):
            report["flight"] = case_flight(args, world, geo, out)
    finally:
        (out / "mavlink_report.json").write_text(json.dumps(report, indent=2, default=str))
        rclpy.try_shutdown()
    print(f"report: {out / 'mavlink_report.json'}")
    if FAILURES:
        print(f"{len(FAILURES)} check(s) failed:")
        for x in FAILURES:
            print("  -", x)
        sys.exit(1)
    print("MAVLink bridge: all checks passed")


if __name__ == "__main__":
    main()
