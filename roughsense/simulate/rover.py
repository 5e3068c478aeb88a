"""Rover motion along a path and the IMU it produces (a Leo Rover-like body model).

Chain, all seeded and deterministic:

1. **Motion**: rest, a trapezoidal speed profile at the commanded speed (acceleration
   ``accel``), stop at the end of the path (or of the duration cap), rest.
2. **Wheel contact**: each of the four wheels (wheelbase x track) follows the terrain as a disc
   of radius ``wheel_radius`` and width ``wheel_width``: its centre height is the maximum over
   the contact patch of ``h(u) + sqrt(R^2 - u^2)`` — the envelope a rigid wheel rides on, so a
   wheel cannot follow features smaller than itself.
3. **Ground response**: the small-scale part of each wheel's excitation (the contact height minus
   its ``response_scale`` [m] moving average) is multiplied by the terrain's response gain at the
   wheel (compliant ground < 1 swallows it, hard ground > 1 transmits more). The LiDAR never sees
   the gain.
4. **Body**: heave, pitch and roll inputs from the four wheels (mean, front-rear / wheelbase,
   left-right / track) drive three base-excited spring-dampers (tyre and rocker compliance,
   natural frequency ``f_heave``/``f_tilt``, damping ratio ``zeta``).
5. **IMU** (specific force, sensor frame = body frame, at lever arm ``imu_lever`` from the body's
   rotation centre): body acceleration (path-following longitudinal and centripetal terms, heave,
   angular-acceleration lever terms) minus gravity, rotated into the tilted body frame; a motor
   vibration line at ``motor_hz`` (27.5 Hz) with a weak 2nd harmonic, amplitude proportional to
   the wheel speed; white noise and a slowly wandering bias; anti-alias low-pass and decimation
   from the internal rate to ``imu_rate`` (200 Hz).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from roughsense.core.records import ImuBatch
from roughsense.errors import ConfigError
from roughsense.simulate.lidar import PoseTrack
from roughsense.simulate.terrain import Terrain

G = 9.80665


@dataclass(frozen=True)
class RoverParams:
    """Body, suspension and IMU settings of a Leo Rover-like platform."""

    wheelbase: float = 0.30  #: front-rear axle distance [m]
    track: float = 0.36  #: left-right wheel distance [m]
    wheel_radius: float = 0.065  #: [m]
    wheel_width: float = 0.07  #: [m]
    f_heave: float = 8.0  #: natural frequency of the heave mode [Hz]
    f_tilt: float = 6.0  #: natural frequency of the pitch and roll modes [Hz]
    zeta: float = 0.3  #: damping ratio of the body modes [-]
    response_scale: float = (
        0.30  #: length [m] separating small-scale excitation (scaled by the gain) from relief
    )
    imu_lever: tuple = (0.05, 0.0, 0.235)  #: IMU position from the body's rotation centre [m]
    accel: float = 0.5  #: acceleration / deceleration of the speed profile [m/s^2]
    rest_start: float = 2.0  #: standing still before driving [s]
    rest_end: float = 1.0  #: standing still after stopping [s]
    motor_hz: float = 27.5  #: motor vibration line [Hz]
    motor_gain: float = 1.2  #: motor line amplitude per wheel speed [(m/s^2)/(m/s)]
    motor_axes: tuple = (0.6, 0.4, 1.0)  #: relative motor line amplitude on x, y, z
    motor_harmonic: float = 0.25  #: 2nd harmonic amplitude relative to the fundamental
    motor_jitter_hz: float = 0.1  #: std of the slow wander of the motor line frequency [Hz]
    noise: float = 0.02  #: white accelerometer noise std per axis [m/s^2]
    bias: float = 0.02  #: std of the constant bias per axis [m/s^2]
    bias_walk: float = 0.002  #: std of the bias wander over the run [m/s^2]
    imu_rate: float = 200.0  #: IMU output rate [Hz]
    internal_rate: float = 1000.0  #: rate of the body simulation [Hz]
    contact_step: float = 0.004  #: spacing of the wheel contact samples along the path [m]

    def __post_init__(self):
        for nm in (
            "wheelbase",
            "track",
            "wheel_radius",
            "wheel_width",
            "f_heave",
            "f_tilt",
            "zeta",
            "response_scale",
            "accel",
            "imu_rate",
            "internal_rate",
            "contact_step",
            "motor_hz",
        ):
            if not getattr(self, nm) > 0:
                raise ConfigError(f"rover {nm} = {getattr(self, nm)!r}: expected > 0")
        r = self.internal_rate / self.imu_rate
        if abs(r - round(r)) > 1e-9 or round(r) < 1:
            raise ConfigError(
                f"rover internal_rate = {self.internal_rate} Hz must be an integer multiple of "
                f"imu_rate = {self.imu_rate} Hz"
            )


# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Motion:
    """Planned motion on the internal time grid: t [s], arc length s [m], speed v [m/s], accel a [m/s^2]."""

    t: np.ndarray
    s: np.ndarray
    v: np.ndarray
    a: np.ndarray
    v_cmd: float
    t_move: tuple[float, float]  # start and end of driving [s]
    length: float  # driven length [m]


def plan_motion(
    path_length: float, speed: float, params: RoverParams, t0: float = 0.0, max_duration: float | None = None
) -> Motion:
    """Rest, trapezoidal speed profile to the end of the path, rest. With ``max_duration`` [s]
    the driven length is shortened so that the whole run (rests included) fits."""
    if not speed > 0:
        raise ConfigError(f"speed = {speed!r}: expected > 0 m/s")
    a = params.accel
    L = float(path_length)

    def drive_time(length):
        da = speed * speed / a
        if length >= da:
            return length / speed + speed / a
        return 2 * math.sqrt(length / a)

    if max_duration is not None:
        budget = max_duration - params.rest_start - params.rest_end
        if budget <= 0:
            raise ConfigError(
                f"duration = {max_duration} s: must exceed the rests "
                f"({params.rest_start + params.rest_end} s)"
            )
        if drive_time(L) > budget:
            L = min(L, speed * (budget - speed / a)) if budget > 2 * speed / a else a * (budget / 2) ** 2
    T = drive_time(L)
    vpk = min(speed, math.sqrt(a * L))
    ta = vpk / a
    dt = 1.0 / params.internal_rate
    total = params.rest_start + T + params.rest_end
    n = int(round(total / dt)) + 1
    tt = dt * np.arange(n)
    tau = tt - params.rest_start
    s = np.zeros(n)
    v = np.zeros(n)
    acc = np.zeros(n)
    m1 = (tau > 0) & (tau <= ta)
    m2 = (tau > ta) & (tau <= T - ta)
    m3 = (tau > T - ta) & (tau <= T)
    m4 = tau > T
    s[m1] = 0.5 * a * tau[m1] ** 2
    v[m1] = a * tau[m1]
    acc[m1] = a
    s[m2] = 0.5 * a * ta**2 + vpk * (tau[m2] - ta)
    v[m2] = vpk
    r = T - tau[m3]
    s[m3] = L - 0.5 * a * r**2
    v[m3] = a * r
    acc[m3] = -a
    s[m4] = L
    return Motion(
        t0 + tt,
        np.clip(s, 0, L),
        v,
        acc,
        float(speed),
        (t0 + params.rest_start, t0 + params.rest_start + T),
        L,
    )


@dataclass(frozen=True)
class PathGeom:
    """Arc-length parametrised path: s [m], x, y [m], heading [rad], curvature [1/m]."""

    s: np.ndarray
    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    curvature: np.ndarray

    @classmethod
    def from_polyline(cls, xy: np.ndarray, smooth: float = 0.1) -> PathGeom:
        xy = np.asarray(xy, float)
        d = np.hypot(*np.diff(xy, axis=0).T)
        keep = np.concatenate([[True], d > 1e-9])
        xy = xy[keep]
        s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
        # resample uniformly, then smooth heading for a well-defined curvature
        step = 0.01
        su = np.arange(0.0, s[-1] + 1e-12, step)
        x = np.interp(su, s, xy[:, 0])
        y = np.interp(su, s, xy[:, 1])
        hd = np.unwrap(np.arctan2(np.gradient(y), np.gradient(x)))
        k = max(1, int(smooth / step))
        if k > 1 and len(hd) > 2 * k:
            ker = np.ones(k) / k
            hd = np.convolve(np.pad(hd, (k, k), mode="edge"), ker, mode="same")[k:-k]
        curv = np.gradient(hd, step)
        return cls(su, x, y, hd, curv)

    @property
    def length(self) -> float:
        return float(self.s[-1])

    def at(self, s: np.ndarray):
        """x, y, heading, curvature at arc length(s) s [m]."""
        return (
            np.interp(s, self.s, self.x),
            np.interp(s, self.s, self.y),
            np.interp(s, self.s, self.heading),
            np.interp(s, self.s, self.curvature),
        )


# --------------------------------------------------------------------------------------------
def wheel_positions(px, py, heading, params: RoverParams) -> np.ndarray:
    """(n, 4, 2) wheel centres (front-left, front-right, rear-left, rear-right) in the xy plane."""
    c, s = np.cos(heading), np.sin(heading)
    offs = np.array([[1, 1], [1, -1], [-1, 1], [-1, -1]], float) * [params.wheelbase / 2, params.track / 2]
    wx = px[:, None] + c[:, None] * offs[:, 0] - s[:, None] * offs[:, 1]
    wy = py[:, None] + s[:, None] * offs[:, 0] + c[:, None] * offs[:, 1]
    return np.stack([wx, wy], -1)


def wheel_contact(
    terrain: Terrain,
    wx: np.ndarray,
    wy: np.ndarray,
    heading: np.ndarray,
    params: RoverParams,
    n_long: int = 13,
    n_lat: int = 3,
) -> np.ndarray:
    """Height [m] of the lowest point of a rigid wheel resting on the terrain (envelope of the
    heightfield under a disc of radius R and the wheel's width), same shape as wx."""
    R = params.wheel_radius
    u = np.linspace(-R, R, n_long)
    lift = np.sqrt(np.maximum(R * R - u * u, 0.0)) - R  # disc profile relative to its bottom
    w = np.linspace(-0.4 * params.wheel_width, 0.4 * params.wheel_width, n_lat) if n_lat > 1 else np.zeros(1)
    heading = np.broadcast_to(np.asarray(heading, float), np.shape(wx))
    c = np.cos(heading)[..., None, None]
    s = np.sin(heading)[..., None, None]
    X = wx[..., None, None] + c * u[:, None] - s * w[None, :]
    Y = wy[..., None, None] + s * u[:, None] + c * w[None, :]
    h = terrain.height_at(X, Y) + lift[:, None]
    return h.reshape(wx.shape + (-1,)).max(-1)


def _moving_average(x: np.ndarray, k: int) -> np.ndarray:
    from scipy.ndimage import uniform_filter1d

    return uniform_filter1d(x, k, axis=0, mode="nearest") if k > 1 else x.copy()


def _second_order(u: np.ndarray, fn: float, zeta: float, fs: float) -> np.ndarray:
    """Base-excited spring-damper x'' = w^2 (u - x) + 2 zeta w (u' - x') by the bilinear transform,
    started at rest on u[0]."""
    from scipy import signal

    w = 2 * math.pi * fn
    b, a = signal.bilinear([2 * zeta * w, w * w], [1.0, 2 * zeta * w, w * w], fs)
    zi = signal.lfilter_zi(b, a) * u[0]
    return signal.lfilter(b, a, u, zi=zi)[0]


@dataclass(frozen=True)
class BodyMotion:
    """Simulated body on the internal grid: true base pose track and the IMU signal before noise."""

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    z: np.ndarray  # base_footprint height (filtered mean wheel contact) [m]
    roll: np.ndarray
    pitch: np.ndarray
    yaw: np.ndarray
    v: np.ndarray
    gain: np.ndarray  # response gain under the body centre [-]
    specific_force: np.ndarray  # (n, 3) terrain + motion + gravity, body frame [m/s^2]

    def pose_track(self) -> PoseTrack:
        return PoseTrack(
            self.t,
            np.column_stack([self.x, self.y, self.z]),
            np.column_stack([self.roll, self.pitch, self.yaw]),
        )


def simulate_body(terrain: Terrain, path: PathGeom, motion: Motion, params: RoverParams) -> BodyMotion:
    """Body pose and noise-free specific force along ``motion`` (see the module doc)."""
    ds = params.contact_step
    sg = np.arange(0.0, motion.length + ds, ds)
    px, py, hd, _ = path.at(sg)
    W = wheel_positions(px, py, hd, params)
    hw = wheel_contact(terrain, W[..., 0], W[..., 1], np.repeat(hd[:, None], 4, 1), params)
    gw = terrain.gain_at(W[..., 0], W[..., 1])
    k = max(1, int(round(params.response_scale / ds)))
    lf = _moving_average(hw, k)
    he = lf + gw * (hw - lf)
    fl, fr, rl, rr = he.T
    heave_in = he.mean(1)
    pitch_in = -np.arctan2(0.5 * (fl + fr) - 0.5 * (rl + rr), params.wheelbase)
    roll_in = np.arctan2(0.5 * (fl + rl) - 0.5 * (fr + rr), params.track)

    fs = params.internal_rate
    s = motion.s
    bx, by, yaw, kappa = path.at(s)
    z = _second_order(np.interp(s, sg, heave_in), params.f_heave, params.zeta, fs)
    pitch = _second_order(np.interp(s, sg, pitch_in), params.f_tilt, params.zeta, fs)
    roll = _second_order(np.interp(s, sg, roll_in), params.f_tilt, params.zeta, fs)

    def dd(x):
        out = np.zeros_like(x)
        out[1:-1] = (x[2:] - 2 * x[1:-1] + x[:-2]) * fs * fs
        return out

    zdd, pdd, rdd = dd(z), dd(pitch), dd(roll)
    # world acceleration of the body centre: path following + heave
    a_lon = motion.a
    a_lat = motion.v**2 * kappa
    cy, sy = np.cos(yaw), np.sin(yaw)
    aw = np.column_stack([cy * a_lon - sy * a_lat, sy * a_lon + cy * a_lat, zdd + G])
    # into the body frame: R^T with R = Rz(yaw) Ry(pitch) Rx(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cr, sr = np.cos(roll), np.sin(roll)
    # first undo yaw
    ux = cy * aw[:, 0] + sy * aw[:, 1]
    uy = -sy * aw[:, 0] + cy * aw[:, 1]
    uz = aw[:, 2]
    # then pitch (about y), then roll (about x)
    vx = cp * ux - sp * uz
    vz = sp * ux + cp * uz
    fx = vx
    fy = cr * uy + sr * vz
    fz = -sr * uy + cr * vz
    # lever arm of the IMU: alpha x r with alpha = (roll'', pitch'', 0)
    rx, ry, rz = params.imu_lever
    fx = fx + pdd * rz
    fy = fy - rdd * rz
    fz = fz + rdd * ry - pdd * rx
    gain = terrain.gain_at(bx, by)
    return BodyMotion(motion.t, bx, by, z, roll, pitch, yaw, motion.v, gain, np.column_stack([fx, fy, fz]))


# --------------------------------------------------------------------------------------------
def motor_vibration(
    t: np.ndarray, wheel_speed: np.ndarray, params: RoverParams, rng: np.random.Generator
) -> np.ndarray:
    """(n, 3) motor line: 27.5 Hz (wandering slowly by ``motor_jitter_hz``) + 2nd harmonic,
    amplitude ``motor_gain * |wheel speed|``, per-axis amplitudes and random phases."""
    dt = np.diff(t, prepend=t[0])
    # slow frequency wander: smoothed random walk, std motor_jitter_hz
    n = len(t)
    wander = np.cumsum(rng.standard_normal(n)) * math.sqrt(dt.mean() if n > 1 else 1e-3)
    if n > 1:
        wander = wander - wander.mean()
        sd = wander.std()
        wander = wander * (params.motor_jitter_hz / sd) if sd > 0 else wander
    phase = 2 * math.pi * np.cumsum((params.motor_hz + wander) * dt)
    amp = params.motor_gain * np.abs(wheel_speed)
    ph = rng.uniform(0, 2 * math.pi, (2, 3))
    ax = np.asarray(params.motor_axes, float)
    out = np.empty((n, 3))
    for j in range(3):
        out[:, j] = (
            amp * ax[j] * (np.sin(phase + ph[0, j]) + params.motor_harmonic * np.sin(2 * phase + ph[1, j]))
        )
    return out


def imu_output(t: np.ndarray, force: np.ndarray, params: RoverParams, rng: np.random.Generator) -> ImuBatch:
    """Add bias and noise, anti-alias and decimate the internal-rate specific force to the IMU rate."""
    from scipy import signal

    n = len(t)
    bias = rng.standard_normal(3) * params.bias
    walk = np.cumsum(rng.standard_normal((n, 3)), axis=0)
    walk -= walk.mean(0)
    sd = walk.std(0)
    walk = walk * (params.bias_walk / np.where(sd > 0, sd, 1.0))
    q = int(round(params.internal_rate / params.imu_rate))
    sos = signal.butter(4, 0.4 * params.imu_rate, fs=params.internal_rate, output="sos")
    x = force + bias + walk
    zi = signal.sosfilt_zi(sos)[:, :, None] * x[0][None, None, :]
    y = signal.sosfilt(sos, x, axis=0, zi=zi)[0][::q]
    # white noise is added at the output rate (the sensor's own noise floor)
    y = y + rng.standard_normal(y.shape) * params.noise
    return ImuBatch(t[::q].copy(), y)


def simulate_stationary(
    seconds: float = 30.0,
    speed: float = 0.3,
    seed: int = 0,
    params: RoverParams | None = None,
    t0: float = 1.7e9,
) -> ImuBatch:
    """IMU of the rover standing on a support with its wheels spinning in the air at ``speed``:
    gravity, the motor line, bias and noise only (the paper's *stationary* experiment)."""
    params = params or RoverParams()
    if not seconds > 0:
        raise ConfigError(f"seconds = {seconds!r}: expected > 0")
    if not speed >= 0:
        raise ConfigError(f"speed = {speed!r}: expected >= 0 m/s")
    rng = np.random.default_rng([seed, 9001])
    n = int(round(seconds * params.internal_rate))
    t = t0 + np.arange(n) / params.internal_rate
    f = np.zeros((n, 3))
    f[:, 2] = G
    f += motor_vibration(t, np.full(n, float(speed)), params, rng)
    return imu_output(t, f, params, rng)
