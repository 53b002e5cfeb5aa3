"""The harness's own model of the world, written from MODEL.md without the Rust code.

Terrain from the exported GeoTIFF (tifffile), radar truth moving along patrol routes, the UAV
kinematics of MODEL section 2 (constant-rate arc, strict altitude model: the climb rate is integrated exactly), and the detection check
of MODEL sections 1-4 (bilinear terrain, sampled line of sight, radar equation from the
physical parameters, heading-dependent RCS). Frame: ENU `map` metres, origin at the centre of
the south-west DEM cell; grid row r = rows - 1 - y / cell, column c = x / cell.
"""

import json
import math
from pathlib import Path

import numpy as np
import tifffile

C_LIGHT = 299_792_458.0
K_BOLTZMANN = 1.380649e-23


def db(x):
    return 10.0 ** (x / 10.0)


class World:
    def __init__(self, export_dir):
        export_dir = Path(export_dir)
        self.sc = json.loads((export_dir / "scenario.json").read_text())
        self.z = tifffile.imread(export_dir / self.sc["terrain_file"]).astype(np.float64)
        self.rows, self.cols = self.z.shape
        assert (self.rows, self.cols) == (self.sc["rows"], self.sc["cols"])
        self.cell = float(self.sc["cell_size_m"])
        self.zmax = float(self.z.max())
        self.radar_eq = self.sc["radar_equation"]
        self.rcs = self.sc["rcs"]
        self.uav = self.sc["uav"]
        self.clearance = float(self.sc["los_clearance_m"])
        self.eta = self.metric(self.radar_eq["r_max_m"], self.radar_eq["sigma_ref_m2"])

    # -- terrain -------------------------------------------------------------------------
    def grid(self, x, y):
        return self.rows - 1 - y / self.cell, x / self.cell

    def on_map(self, x, y):
        return 0 <= x <= (self.cols - 1) * self.cell and 0 <= y <= (self.rows - 1) * self.cell

    def height_rc(self, r, c):
        r = min(max(r, 0.0), self.rows - 1.0)
        c = min(max(c, 0.0), self.cols - 1.0)
        i, j = min(int(math.floor(r)), self.rows - 2), min(int(math.floor(c)), self.cols - 2)
        a, b = r - i, c - j
        z = self.z
        return ((1 - a) * (1 - b) * z[i, j] + a * (1 - b) * z[i + 1, j]
                + (1 - a) * b * z[i, j + 1] + a * b * z[i + 1, j + 1])

    def height(self, x, y):
        return self.height_rc(*self.grid(x, y))

    def visible(self, radar_xyz, target_xyz):
        """Sampled LOS (MODEL section 1): N = ceil(distance in cells) interior samples."""
        (rx, ry, rh), (tx, ty, th) = radar_xyz, target_xyz
        r0, c0 = self.grid(rx, ry)
        r1, c1 = self.grid(tx, ty)
        n = max(1, int(math.ceil(math.hypot(r1 - r0, c1 - c0))))
        lam = np.arange(1, n + 1) / (n + 1)
        ray = rh + lam * (th - rh)
        rr = r0 + lam * (r1 - r0)
        cc = c0 + lam * (c1 - c0)
        low = ray <= self.zmax + self.clearance
        if not low.any():
            return True
        rr, cc, ray = rr[low], cc[low], ray[low]
        rr = np.clip(rr, 0, self.rows - 1)
        cc = np.clip(cc, 0, self.cols - 1)
        i = np.minimum(np.floor(rr).astype(int), self.rows - 2)
        j = np.minimum(np.floor(cc).astype(int), self.cols - 2)
        a, b = rr - i, cc - j
        z = self.z
        ground = ((1 - a) * (1 - b) * z[i, j] + a * (1 - b) * z[i + 1, j]
                  + (1 - a) * b * z[i, j + 1] + a * b * z[i + 1, j + 1])
        return not np.any(ground + self.clearance >= ray)

    # -- radar ---------------------------------------------------------------------------
    def metric(self, range_m, sigma):
        p = self.radar_eq
        lam = C_LIGHT / p["frequency_hz"]
        num = (db(p["processing_gain_db"]) * p["n_coherent"] * p["peak_power_w"]
               * db(p["gain_tx_db"]) * db(p["gain_rx_db"]) * lam * lam * sigma)
        den = ((4 * math.pi) ** 3 * max(range_m, 1.0) ** 4 * K_BOLTZMANN * p["noise_temperature_k"]
               * p["bandwidth_hz"] * db(p["noise_figure_db"]) * db(p["losses_db"]))
        return num / den

    def sigma(self, uav_x, uav_y, yaw, radar_x, radar_y):
        """RCS seen by the radar: aspect between the UAV's heading and the bearing to the radar."""
        bearing = math.atan2(radar_y - uav_y, radar_x - uav_x)
        a = (bearing - yaw + math.pi) % (2 * math.pi) - math.pi
        f, s = self.rcs["sigma_front_m2"], self.rcs["sigma_side_m2"]
        return f + (s - f) * math.sin(a) ** 2

    def detection(self, x, y, h, yaw, radars):
        """Max-fused metric over radars [(x, y, antenna_agl)], and whether any has LOS in range.
        yaw=None uses sigma_max."""
        best, los_any = 0.0, False
        for (rx, ry, hr) in radars:
            rng = math.hypot(x - rx, y - ry)
            if rng > self.radar_eq["r_max_m"]:
                continue
            sig = self.rcs["sigma_side_m2"] if yaw is None else self.sigma(x, y, yaw, rx, ry)
            if not self.visible((rx, ry, self.height(rx, ry) + hr), (x, y, h)):
                continue
            los_any = True
            best = max(best, self.metric(rng, sig))
        return best, los_any


class Patrol:
    """A radar moving at constant speed along a waypoint route (ping-pong or loop)."""

    def __init__(self, rid, route, speed, mode="ping_pong", offset=0.0, antenna=15.0):
        self.id, self.speed, self.antenna = rid, speed, antenna
        pts = [tuple(p) for p in route]
        if mode == "ping_pong" and len(pts) > 1:
            pts = pts + pts[-2::-1]
        else:
            pts = pts + [pts[0]]
        self.pts = pts
        self.cum = [0.0]
        for a, b in zip(pts, pts[1:]):
            self.cum.append(self.cum[-1] + math.hypot(b[0] - a[0], b[1] - a[1]))
        self.length = self.cum[-1]
        self.offset = offset

    def state(self, t):
        if self.length <= 0 or self.speed == 0:
            return self.pts[0], (0.0, 0.0)
        s = (self.offset + self.speed * t) % self.length
        k = max(i for i in range(len(self.cum) - 1) if self.cum[i] <= s)
        a, b = self.pts[k], self.pts[k + 1]
        seg = self.cum[k + 1] - self.cum[k]
        f = (s - self.cum[k]) / seg if seg > 0 else 0.0
        ux, uy = ((b[0] - a[0]) / seg, (b[1] - a[1]) / seg) if seg > 0 else (0.0, 0.0)
        return (a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])), (self.speed * ux, self.speed * uy)


class Uav:
    """MODEL section 2 with the constant-rate arc. `strict` (default, what an autopilot does):
    the commanded climb rate is integrated exactly and nothing keeps the aircraft in the AGL
    band; `strict=False` is the paper's clip."""

    def __init__(self, world, x, y, h, yaw, strict=True):
        self.w, self.x, self.y, self.h, self.yaw = world, x, y, h, yaw
        self.strict = strict

    def step(self, yaw_rate, climb, speed, dt):
        u = self.w.uav
        yaw_rate = max(-u["omega_max_rad_s"], min(u["omega_max_rad_s"], yaw_rate))
        climb = max(-u["vz_max_mps"], min(u["vz_max_mps"], climb))
        if abs(yaw_rate) < 1e-9:
            self.x += speed * dt * math.cos(self.yaw)
            self.y += speed * dt * math.sin(self.yaw)
        else:
            y1 = self.yaw + yaw_rate * dt
            rad = speed / yaw_rate
            self.x += rad * (math.sin(y1) - math.sin(self.yaw))
            self.y -= rad * (math.cos(y1) - math.cos(self.yaw))
            self.yaw = y1
        self.yaw = (self.yaw + math.pi) % (2 * math.pi) - math.pi
        if self.strict:
            self.h += climb * dt
            return
        ground = self.w.height(self.x, self.y)
        agl = self.h + climb * dt - ground
        agl = max(u["h_min_agl_m"], min(u["h_max_agl_m"], agl))
        self.h = ground + agl
