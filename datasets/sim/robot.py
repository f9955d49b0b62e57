"""A Pioneer P3-DX-like differential-drive robot following waypoints like a careful teleoperator."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from smokenav.core.geometry import Pose2D, wrap_angle


@dataclass(frozen=True, slots=True)
class DriveParams:
    """Speeds of the study's runs and a P3-DX's geometry (SI units)."""

    max_speed: float = 0.3  # m/s
    max_turn_rate: float = 0.5  # rad/s
    max_accel: float = 0.5  # m/s^2
    max_turn_accel: float = 1.5  # rad/s^2
    waypoint_tolerance: float = 0.15  # m
    turn_in_place_above: float = math.radians(50.0)  # heading error at which it stops to turn
    wheel_radius: float = 0.0975  # m (195 mm wheels)
    half_axle: float = 0.1905  # m (381 mm wheel separation)
    rate_hz: float = 100.0  # integration rate of the true motion
    max_duration_s: float = 1800.0


@dataclass(frozen=True, slots=True, eq=False)
class Motion:
    """The true motion: stamps (s from the start), poses, body speeds, at the integration rate."""

    t: NDArray[np.float64]
    poses: NDArray[np.float64]  # (N, 3)
    v: NDArray[np.float64]  # forward speed over [t_k, t_k+1)
    w: NDArray[np.float64]  # turn rate over [t_k, t_k+1)
    u: NDArray[np.float64] | None = None  # lateral speed (left, REP 103) over [t_k, t_k+1); None: zero

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    def pose_at(self, t: NDArray[np.float64]) -> NDArray[np.float64]:
        """Exact poses at times ``t`` (constant v, w inside each integration step)."""
        tq = np.clip(np.asarray(t, dtype=np.float64), 0.0, self.t[-1])
        k = np.clip(np.searchsorted(self.t, tq, side="right") - 1, 0, self.t.size - 1)
        dt = tq - self.t[k]
        p = self.poses[k]
        return _advance(p, self.v[k], self.w[k], dt, None if self.u is None else self.u[k])


def _advance(p: NDArray[np.float64], v: NDArray[np.float64], w: NDArray[np.float64], dt: NDArray[np.float64],
             u: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
    """Exact motion from poses ``p`` for ``dt`` at constant body velocities (forward ``v``, lateral ``u``, turn
    ``w``): a unicycle when ``u`` is None."""
    th = p[..., 2]
    dth = w * dt
    small = np.abs(dth) < 1e-9
    safe_w = np.where(small, 1.0, w)
    s1, c1 = np.sin(th + dth), np.cos(th + dth)
    s0, c0 = np.sin(th), np.cos(th)
    dx = np.where(small, v * dt * np.cos(th + dth / 2), v / safe_w * (s1 - s0))
    dy = np.where(small, v * dt * np.sin(th + dth / 2), -v / safe_w * (c1 - c0))
    if u is not None:
        dx = dx + np.where(small, -u * dt * np.sin(th + dth / 2), u / safe_w * (c1 - c0))
        dy = dy + np.where(small, u * dt * np.cos(th + dth / 2), u / safe_w * (s1 - s0))
    out = np.empty_like(p)
    out[..., 0] = p[..., 0] + dx
    out[..., 1] = p[..., 1] + dy
    out[..., 2] = (th + dth + np.pi) % (2 * np.pi) - np.pi
    return out


def drive(start: Pose2D, waypoints: tuple[tuple[float, float], ...], params: DriveParams = DriveParams()
          ) -> Motion:
    """Follow the waypoints: turn towards the next one, slow in turns, stop to turn on sharp corners."""
    dt = 1.0 / params.rate_hz
    pose = np.array([start.x, start.y, start.theta])
    v = w = 0.0
    ts, ps, vs, ws = [0.0], [pose.copy()], [], []
    k = 0
    t = 0.0
    while k < len(waypoints) and t < params.max_duration_s:
        gx, gy = waypoints[k]
        dx, dy = gx - pose[0], gy - pose[1]
        dist = math.hypot(dx, dy)
        if dist < params.waypoint_tolerance:
            k += 1
            continue
        err = wrap_angle(math.atan2(dy, dx) - pose[2])
        w_cmd = max(-params.max_turn_rate, min(params.max_turn_rate, 1.5 * err))
        last = k == len(waypoints) - 1
        v_cmd = 0.0 if abs(err) > params.turn_in_place_above else params.max_speed * math.cos(err) ** 2
        if last:
            v_cmd = min(v_cmd, 0.6 * dist + 0.03)
        v += max(-params.max_accel * dt, min(params.max_accel * dt, v_cmd - v))
        w += max(-params.max_turn_accel * dt, min(params.max_turn_accel * dt, w_cmd - w))
        pose = _advance(pose, np.float64(v), np.float64(w), np.float64(dt))
        t += dt
        vs.append(v)
        ws.append(w)
        ts.append(t)
        ps.append(pose.copy())
    # come to rest for one second so the log ends still
    for _ in range(int(params.rate_hz)):
        vs.append(0.0)
        ws.append(0.0)
        t += dt
        ts.append(t)
        ps.append(pose.copy())
    vs.append(0.0)
    ws.append(0.0)
    return Motion(np.array(ts), np.array(ps), np.array(vs), np.array(ws))


def motion_from_poses(t: NDArray[np.float64], poses: NDArray[np.float64], lateral: bool = False) -> Motion:
    """A Motion through given stamped poses (e.g. a real log's trajectory), constant velocities in between.

    Each step's body velocities are chosen so the exact motion lands on the next pose. Without ``lateral``
    the motion is a unicycle's (forward speed and turn rate, travelling the chord length; sideways motion a
    unicycle cannot make is dropped); with it the step also carries a lateral speed, so the motion passes
    through every given pose exactly (a twin replays an estimated path as it is).
    """
    t = np.asarray(t, dtype=np.float64)
    p = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
    dt = np.diff(t)
    if (dt <= 0).any():
        raise ValueError("motion_from_poses: stamps must increase")
    dth = (np.diff(p[:, 2]) + np.pi) % (2 * np.pi) - np.pi
    if lateral:
        # displacement in the start frame = sinc(dth/2) R(dth/2) (v, u) dt; invert
        c, s = np.cos(p[:-1, 2]), np.sin(p[:-1, 2])
        d = np.diff(p[:, :2], axis=0)
        bx, by = c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]
        half = dth / 2
        sinc = np.where(np.abs(half) > 1e-12, np.sin(half) / np.where(np.abs(half) > 1e-12, half, 1.0), 1.0)
        ch, sh = np.cos(half), np.sin(half)
        v = (ch * bx + sh * by) / sinc / dt
        u = (-sh * bx + ch * by) / sinc / dt
        return Motion(t - t[0], p.copy(), np.append(v, 0.0), np.append(dth / dt, 0.0), np.append(u, 0.0))
    chord = np.hypot(*np.diff(p[:, :2], axis=0).T)
    heading = np.arctan2(np.diff(p[:, 1]), np.diff(p[:, 0]))
    sign = np.where(np.cos(heading - (p[:-1, 2] + dth / 2)) >= 0, 1.0, -1.0)
    arc = np.where(np.abs(dth) > 1e-9, chord * (dth / 2) / np.sin(np.where(np.abs(dth) > 1e-9, dth / 2, 1.0)),
                   chord)
    v = np.append(sign * arc / dt, 0.0)
    w = np.append(dth / dt, 0.0)
    return Motion(t - t[0], p.copy(), v, w)
