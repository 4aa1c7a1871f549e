"""The MER mobility executive: a flight-software stand-in for directed driving.

It runs as the rover's does, at its pose-update rate (8 Hz from IMU and wheel
odometry, ``reference/MER.md``, Maimone et al.): each update it receives the sensor
readings (:class:`SensorReadings`: steering and wheel encoders, the IMU attitude
quaternion, rocker and bogie angles) and returns the servo commands
(:class:`ActuatorCommands`: four steering targets, six wheel rates, held until the
next update) with its status (RUNNING, DONE, or STOPPED with a :class:`Reason`).
It never sees the true pose; a visual-odometry fix (``visual_pose``) arrives only
when it asks for one.

Commands (sequence names, SI arguments): DRIVE, ARC, TURN, TURN_TO, GOTO_WAYPOINT
(directed, or autonav with a navigator), WAIT. Each is a queue of phases:

* steer: the corner wheels slew at ``steer_rate`` to the steering of the move
  (``rehearsal.kinematics.mobility``), the wheels held; the phase ends when the steering
  encoders are within ``steer_tolerance`` of the targets (MER steers, waits for the
  steering, then drives);
* move: the six wheels follow a rate profile consistent with the arc, wheel i at
  ``k_i`` rad per metre of the turn centre's path (``k_i = r_i / (|rho| R_w)``, r_i its
  path radius) or per radian of a turn in place. Each update's profile step
  ``delta`` is the measured remainder less the wheels' lag behind the profile, capped
  at the nominal rate (C at ``drive_speed`` on a DRIVE; on an ARC at
  :func:`rehearsal.kinematics.mobility.arc_speed`, the fastest wheel at ``drive_speed``, as
  quick-sim), so the move ends on the measured progress; a PI position loop
  (``rate = k_i delta / T + K e_i + I_i``, ``e_i = theta_ref - theta``, ``I_i`` the
  integral of ``K_I e_i``, in a move of its part along ``k``) keeps every wheel on its
  profile, as MER's motor controllers track position profiles. The integral carries a
  steady load (a slope): without it a wheel stands off its reference by the load over
  the loop's stiffness, which on a slope of 8 deg or more along the fall line left the
  drive a few mm short of (or past) its length for good. It carries over into the
  holds, so a held rover does not roll when a command starts or ends;
* pause: wheels held until a time (WAIT, or a visual-odometry update);
* plan: GOTO_WAYPOINT's re-check, :func:`next_waypoint_primitive` on the estimate; with
  ``mode=autonav`` the navigator's look and arc vote (``MobilityExecutive.navigator``, a
  :class:`fsw_stubs.autonav.Navigator` the simulator attaches: it owns the hazard cameras'
  view), then a hold for the look and the chosen step; no traversable arc stops the
  command (``Reason.NO_PATH``).

Progress, from the executive's own pose estimate. DRIVE and ARC end when the
estimated rover-frame origin has travelled the commanded length along the rover's x
axis (summed update by update); TURN when the IMU heading change since the command
began reaches the angle; TURN_TO when the estimated heading is within
``heading_tolerance`` of the target; GOTO_WAYPOINT when the estimated position is
within the tolerance. Every update also checks the timeout (``timeout=``, or an
executive limit of ``limit_factor`` times the nominal duration when none is given),
the tilt limit and the suspension (bumper) limit; any of them stops the command.

Odometry (:class:`OdometryEstimator`). MER's middle wheels do not steer, so the
instantaneous centre of rotation lies on their axle line and the turn centre C
(midway between the middle wheels, at axle height) moves only along the rover's x
axis. With the IMU heading change ``dpsi`` over an update, wheel i (centre W_i,
rolling direction f_i from its steering) rolls
``R_w dtheta_i = (da e_x + dpsi J (W_i - C)) . f_i``, so the least-squares forward
travel of C is

    da = sum_i f_ix (R_w dtheta_i - dpsi g_i) / sum_i f_ix^2,   g_i = J (W_i - C) . f_i

("mean wheel rotation times radius along the commanded arc"). C moves by ``da`` along
the rover's x axis at mid-update attitude (3-D: a climb rises), and the rover-frame
origin is ``C - R c`` with ``c`` C's place in the rover frame (0.27 m below the origin
on MER): a pitch change swings the origin over the wheels, which the estimate keeps.
Heading, pitch and roll come from the IMU; a visual-odometry fix replaces the
position and re-bases the heading.

Visual odometry (VISODOM on; Maimone et al. 2007 as summarised in MER.md: slow,
used where slip matters). Moves are cut into steps of at most ``vo_max_step`` metres
or ``vo_max_turn`` radians; after each the rover stops for ``vo_update_time`` and the
fix corrects the estimate. DRIVE, ARC and TURN remain relative moves measured by
odometry and IMU; the corrected estimate steers the absolute ones (TURN_TO,
GOTO_WAYPOINT) and every later command.

The slip check (``VISODOM mode=on slip_limit=``; :meth:`MobilityExecutive.set_visodom`).
MER's executive compares the slip visual odometry measures against a limit and stops
the drive (Opportunity sols 601/603: stopped at 44.5 % against 40 %; MER.md). At every
fix, over the step since the previous fix (or since VO came on),

    slip = |fix - odometry estimate| / |odometry estimate - previous fix|

(horizontal; the odometry's position error per metre it believes it travelled: 0 no
slip, 1 no progress, longitudinal and downslope drift alike), skipped when the
odometry travelled less than ``slip_check_min_distance`` (turns in place). Past the
limit the command stops with :attr:`Reason.SLIP_LIMIT`. A failed VO update (no fix)
measures nothing; the next fix measures over both steps.
"""
from __future__ import annotations

import enum
import math
from collections import deque
from dataclasses import dataclass, field, replace
from typing import Any, Mapping

import numpy as np

from rehearsal.model import constants as C
from rehearsal.model import frames
from rehearsal.kinematics import mobility as kin
from rehearsal.errors import ArgumentError, check_ranges
from rehearsal.model.rover import RoverGeometry, load_rover

_CORNER_INDEX = tuple(C.WHEELS.index(w) for w in C.CORNER_WHEELS)
_MIDDLE_INDEX = (C.WHEELS.index("lm"), C.WHEELS.index("rm"))
_J = np.array([[0.0, -1.0], [1.0, 0.0]])

#: Default GOTO_WAYPOINT step between position re-checks, m (the command's ``step=``
#: overrides it). ESTIMATE: MER's autonomous driving looked again every ~0.3 to 0.5 m
#: (MER.md, GESTALT); a directed re-check each half metre lets the IMU heading correct
#: the course that often without turning for every centimetre.
DEFAULT_WAYPOINT_STEP = 0.5
#: Bearing error that makes GOTO_WAYPOINT turn in place before driving, rad. ESTIMATE:
#: small enough that the lateral miss of a 0.5 m step (4 cm) stays inside the default
#: 0.25 m tolerance, large enough that the rover rarely stops to re-steer.
DEFAULT_TURN_THRESHOLD = math.radians(5.0)
#: Smallest turn GOTO_WAYPOINT makes to tighten its final approach, rad. ESTIMATE: four
#: times the executive's turn accuracy (heading_tolerance, 0.25 deg).
MIN_WAYPOINT_TURN = math.radians(1.0)


# --- what the executive reads and commands -----------------------------------------------

@dataclass(frozen=True)
class VisualPose:
    """A visual-odometry fix: the rover-frame origin in the site frame (m) and heading (rad)."""

    position: np.ndarray
    heading: float


@dataclass(frozen=True)
class SensorReadings:
    """One update's sensors. Angles in rad; ``imu_quat`` is the MuJoCo world orientation
    (w, x, y, z) of the IMU site, whose axes are the MER rover frame's (``rover_frame``);
    steering in the order lf, rf, lr, rr, wheels LF LM LR RF RM RR (encoder angles,
    cumulative); rocker and bogie (left, right)."""

    t: float
    steer: np.ndarray
    wheel: np.ndarray
    imu_quat: np.ndarray
    rocker: np.ndarray
    bogie: np.ndarray
    visual_pose: VisualPose | None = None


class Status(str, enum.Enum):
    RUNNING = "running"
    DONE = "done"
    STOPPED = "stopped"


class Reason(str, enum.Enum):
    """Why a command ended."""

    DISTANCE_REACHED = "distance_reached"
    HEADING_REACHED = "heading_reached"
    WAYPOINT_REACHED = "waypoint_reached"
    DURATION_ELAPSED = "duration_elapsed"
    TIMEOUT = "timeout"  # the command's timeout= ran out
    EXECUTIVE_LIMIT = "executive_limit"  # no timeout= given; limit_factor x nominal ran out
    TILT_LIMIT = "tilt_limit"
    SUSPENSION_LIMIT = "suspension_limit"
    STEERING_FAULT = "steering_fault"  # the steering did not reach its targets in time
    STEP_LIMIT = "step_limit"  # GOTO_WAYPOINT used up its primitives
    SLIP_LIMIT = "slip_limit"  # the VO slip check measured more slip than its limit
    NO_PATH = "no_path"  # GOTO_WAYPOINT mode=autonav: no traversable arc (fsw_stubs.autonav)


@dataclass(frozen=True)
class ActuatorCommands:
    """Servo commands held until the next update, and the executive's status.

    ``next_update``: the latest time the executive wants its next call (a pause may be
    skipped to it while the rover is at rest); ``hold``: the wheels are held (the rover
    should be at rest); ``vo_request``: provide ``visual_pose`` at the next call.
    ``ctrl``: other named actuator targets, for controllers other than this one (the
    mobility executive leaves it empty)."""

    steer: np.ndarray
    wheel_rates: np.ndarray
    status: Status = Status.RUNNING
    reason: Reason | None = None
    phase: str = "idle"
    hold: bool = True
    vo_request: bool = False
    next_update: float = math.inf
    ctrl: Mapping[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class PoseEstimate:
    """The executive's own pose: site frame (m), heading/pitch/roll (rad)."""

    position: np.ndarray
    heading: float
    pitch: float
    roll: float

    @property
    def planar(self) -> tuple[float, float, float]:
        return float(self.position[0]), float(self.position[1]), float(self.heading)


@dataclass(frozen=True)
class ExecutiveParams:
    """Executive parameters (SI). Rates and speeds are the quick-sim's
    (:class:`rehearsal.kinematics.mobility.MobilityParams`), so both simulators drive alike."""

    mobility: kin.MobilityParams = kin.DEFAULT_PARAMS
    #: Steering is done when every corner encoder is within this of its target, rad.
    #: ESTIMATE: well below the 1 deg placement-grade figure MER quotes for the arm.
    steer_tolerance: float = math.radians(0.5)
    #: Extra time beyond the slew time for the steering to settle before a fault, s (ESTIMATE).
    steer_settle_timeout: float = 5.0
    #: Wheel position-loop gain, 1/s. ESTIMATE: a quarter of the 8 Hz update rate
    #: (gain x period = 0.25), a well-damped discrete loop.
    wheel_position_gain: float = 2.0
    #: Integral gain of the wheel position loop, 1/s^2 (0: a P loop). A steady load (a
    #: slope, an arm's reaction) slows a rate-servoed wheel by load / servo gain, which a
    #: P loop meets with a standing position error of that over ``wheel_position_gain``:
    #: measured in deep-sim, 2.1-2.2 mm at 8 deg, 3.9-4.0 mm at 15 deg along the fall line
    #: (more than ``distance_tolerance``, so the drive never ended). The integral takes the
    #: error to zero (in a move, the error along the move's wheel profile: ``_servo``).
    #: ESTIMATE: with the loop a pure integrator at 8 Hz, ``K^2 / 4`` (1.0) is the
    #: critically damped choice of the continuous loop; the discrete poles are real (0.82
    #: and 0.91 per update), the slower a 1.4 s time constant.
    wheel_integral_gain: float = 1.0
    #: The integral term is clamped to this, rad/s (anti-windup for a blocked wheel).
    #: ESTIMATE: 2.4 times the largest load a wheel holds just inside the tilt limit,
    #: measured in deep-sim on a 29 deg slope along the fall line: 0.21 rad/s (12 N m at
    #: the servo's kv of 60 N m s/rad) on the downhill wheels, 0.03-0.11 on the others;
    #: below the 0.67 rad/s the servo's 40 N m force limit can carry.
    wheel_integral_limit: float = 0.5
    #: A DRIVE/ARC is done within this of its length, m; a TURN within heading_tolerance.
    #: ESTIMATE, heading: 0.25 deg. A turn in place smaller than that moves the corner
    #: wheels ~4 mm, within what the wheel-soil contact (and MuJoCo's soft contact) takes
    #: up before the rover rotates: a tighter deadband makes a no-op TURN_TO hunt for
    #: tens of seconds (measured: 0.1 deg left a 0.2 deg TURN_TO running > 120 s).
    distance_tolerance: float = 0.001
    heading_tolerance: float = math.radians(0.25)
    #: Onboard tilt limit, rad: MER was operated up to about 30 deg (MER.md, Harrington
    #: & Voorhees 2004); operators set it per drive.
    tilt_limit: float = math.radians(30.0)
    #: A rocker or bogie this close to its bumper stop stops the drive, rad (ESTIMATE).
    suspension_margin: float = math.radians(1.0)
    #: Without timeout=, a command may run this many times its nominal duration
    #: (plus limit_floor s) before the executive gives up (ESTIMATE).
    limit_factor: float = 3.0
    limit_floor: float = 60.0
    #: GOTO_WAYPOINT: default step, turn threshold, most primitives (ESTIMATE).
    waypoint_step: float = DEFAULT_WAYPOINT_STEP
    turn_threshold: float = DEFAULT_TURN_THRESHOLD
    max_waypoint_primitives: int = 100
    #: Visual odometry: the longest step and turn between image pairs (ESTIMATE: VO needs
    #: overlapping stereo pairs; MER-class VO used steps under a metre and turns under
    #: ~20 deg), and the time each update takes with the rover stopped (ESTIMATE: VO made
    #: driving several times slower on MER's 20 MHz processor, MER.md "slow").
    vo_max_step: float = 0.75
    vo_max_turn: float = math.radians(18.0)
    vo_update_time: float = 120.0
    #: The slip check skips a VO step whose odometry travel is below this, m. ESTIMATE: a
    #: tenth of a 0.5 m step, where a few mm of VO noise (MER.md) is still under 10 % slip.
    slip_check_min_distance: float = 0.05

    def __post_init__(self):
        check_ranges(self, "executive",
                     positive=("steer_tolerance", "wheel_position_gain", "distance_tolerance",
                               "heading_tolerance", "tilt_limit", "limit_factor", "waypoint_step",
                               "turn_threshold", "vo_max_step", "vo_max_turn"),
                     nonnegative=("steer_settle_timeout", "suspension_margin", "limit_floor",
                                  "vo_update_time", "wheel_integral_gain", "wheel_integral_limit",
                                  "slip_check_min_distance"))

    @property
    def period(self) -> float:
        return 1.0 / self.mobility.pose_update_hz


DEFAULT_EXECUTIVE_PARAMS = ExecutiveParams()


# --- directed-mode waypoint logic (pure; quick-sim calls it too) -------------------------

def next_waypoint_primitive(pose, target, tolerance: float, *, step: float | None = None,
                            turn_threshold: float = DEFAULT_TURN_THRESHOLD,
                            min_turn: float = MIN_WAYPOINT_TURN) -> tuple:
    """The next directed-mode primitive toward a waypoint.

    ``pose`` = (x, y, heading) (site frame, m, rad), ``target`` = (x, y). Returns
    ``("done",)`` within ``tolerance`` of the target; ``("turn", angle)`` (rad,
    positive clockwise) when the bearing error exceeds ``turn_threshold``, or exceeds
    ``min_turn`` and driving the rest of the way along the current heading would miss
    the target by more than half the tolerance; else ``("drive", min(step, remaining))``.
    ``step`` None is :data:`DEFAULT_WAYPOINT_STEP`. Called in a loop with the pose after
    each primitive it converges while turns land within ``min_turn``: a drive with
    bearing error e leaves ``d |2 sin(e/2)|`` to go.
    """
    x, y, heading = (float(v) for v in np.asarray(pose, float).reshape(-1)[:3])
    tx, ty = (float(v) for v in np.asarray(target, float).reshape(-1)[:2])
    tolerance = float(tolerance)
    if not tolerance > 0.0:
        raise ArgumentError(f"waypoint tolerance must be > 0, got {tolerance!r}")
    step = DEFAULT_WAYPOINT_STEP if step is None else float(step)
    if not step > 0.0:
        raise ArgumentError(f"waypoint step must be > 0, got {step!r}")
    dx, dy = tx - x, ty - y
    remaining = math.hypot(dx, dy)
    if remaining <= tolerance:
        return ("done",)
    error = float(frames.wrap_angle(math.atan2(dy, dx) - heading))
    d = min(step, remaining)
    misses = d >= remaining and remaining * abs(math.sin(error)) > 0.5 * tolerance
    if abs(error) > turn_threshold or (misses and abs(error) > min_turn):
        return ("turn", error)
    return ("drive", d)


# --- IMU and odometry -------------------------------------------------------------------

def _floats(values) -> list:
    """Python floats of a reading (a numpy array, every update: one tolist())."""
    return values.tolist() if isinstance(values, np.ndarray) else [float(v) for v in values]


def _plus(a, b) -> tuple[float, float, float]:
    return a[0] + b[0], a[1] + b[1], a[2] + b[2]



def imu_attitude(quat) -> tuple[float, float, float]:
    """(heading, pitch, roll) from the IMU quaternion: the MuJoCo world orientation of a
    site whose axes are the MER rover frame's (``rover_frame``).

    :func:`rehearsal.model.frames.site_pose_from_mer_frame` of the quaternion's matrix M,
    written out on the five entries it reads (every update asks): R_site_rover = FLIP M
    negates M's rows 1 and 2."""
    m00, _, _, m10, _, _, m20, m21, m22 = frames.matrix_from_quat(quat).ravel().tolist()
    pitch = math.asin(min(1.0, max(-1.0, m20)))  # asin(-R[2, 0])
    return math.atan2(-m10, m00), pitch, math.atan2(-m21, -m22)


def imu_quat_from_attitude(heading: float, pitch: float, roll: float) -> np.ndarray:
    """Inverse of :func:`imu_attitude` (synthetic sensor data): R_world_imu = FLIP R_site_rover."""
    return frames.quat_from_matrix(frames.FLIP @ frames.rotation_from_euler(heading, pitch, roll))


@dataclass(frozen=True)
class OdometryIncrement:
    """One update of dead reckoning: turn-centre travel ``forward`` (m, along the
    rover's x axis), IMU heading change ``heading`` and the heading change the wheels
    alone imply (``wheel_heading``, for turn slip), over ``dt`` s."""

    forward: float = 0.0
    heading: float = 0.0
    wheel_heading: float = 0.0
    dt: float = 0.0
    origin_forward: float = 0.0  # the estimated rover-frame origin's displacement along its x axis, m


class OdometryEstimator:
    """Wheel odometry + IMU attitude (module docstring): the executive's pose."""

    def __init__(self, geometry: RoverGeometry):
        self.geometry = geometry
        self.radius = float(geometry.wheel_radius)
        self.center = kin.turn_center(geometry)
        #: C at axle height in the rover frame: the point that rolls with the middle wheels
        self.axle_center = np.asarray(geometry.wheel_centers, float)[list(_MIDDLE_INDEX)].mean(axis=0)
        self.wheel_xy = np.asarray(geometry.wheel_centers, float)[:, :2]
        self.steer_sign = np.where(np.asarray(geometry.steer_axes)[:, 2] >= 0.0, 1.0, -1.0)
        # each wheel's lever about C turned by 90 deg (g = lever . f), fixed, and the corner
        # wheels' steering signs, as Python numbers: the update runs every update on six
        # wheels, where each numpy call costs more than the arithmetic it does
        self._lever_rows = [tuple(row) for row in ((self.wheel_xy - self.center) @ _J.T).tolist()]
        self._corner_sign = [(i, float(sign)) for i, sign in zip(_CORNER_INDEX, self.steer_sign.tolist())]
        self._axle_center = tuple(self.axle_center.tolist())
        self._prev: SensorReadings | None = None
        # site-frame position of C at axle height, and the estimate's attitude R_site_rover
        # times C's place in the rover frame (the estimate is their difference): 3 floats each
        self._axle = (0.0, 0.0, 0.0)
        self._R_axle = self._axle_center
        self._heading_offset = 0.0
        self._attitude = (0.0, 0.0, 0.0)
        self.last = OdometryIncrement()
        self.before_fix: PoseEstimate | None = None  # the estimate just before the last VO fix

    def directions(self, steer) -> tuple[np.ndarray, np.ndarray]:
        """Rolling directions f (6, 2) and rotation coefficients g (6,) for the corner
        steering ``steer`` (lf, rf, lr, rr)."""
        fx, fy, g = self._rolling(_floats(np.asarray(steer, float)))
        return np.column_stack([fx, fy]), np.array(g)

    def reset(self, readings: SensorReadings, position, heading: float) -> None:
        """Start dead reckoning at a known pose (ground localisation at the start)."""
        self._prev = readings
        h, p, r = imu_attitude(readings.imu_quat)
        self._attitude = (h, p, r)
        self._heading_offset = float(frames.wrap_angle(float(heading) - h))
        self._set_rotation()
        self._axle = _plus(np.asarray(position, float).reshape(3).tolist(), self._R_axle)
        self.last = OdometryIncrement()

    def update(self, readings: SensorReadings) -> OdometryIncrement:
        if self._prev is None:
            raise RuntimeError("odometry used before reset()")
        prev, self._prev = self._prev, readings
        h0, p0, _ = self._attitude
        h1, p1, _ = self._attitude = imu_attitude(readings.imu_quat)
        dpsi = float(frames.wrap_angle(h1 - h0))
        # per wheel, in Python numbers: the rolled arc R_w dtheta, the rolling direction's x
        # component fx and the rotation coefficient g (directions(), at the mean steering)
        radius = self.radius
        rolled = [radius * (a - b) for a, b in zip(_floats(readings.wheel), _floats(prev.wheel))]
        fx, _, g = self._rolling([0.5 * (a + b) for a, b in zip(_floats(readings.steer), _floats(prev.steer))])
        a11 = a12 = a22 = fr = gr = b = 0.0
        for f_i, g_i, r_i in zip(fx, g, rolled):
            a11 += f_i * f_i
            a12 += f_i * g_i
            a22 += g_i * g_i
            fr += f_i * r_i
            gr += g_i * r_i
            b += f_i * (r_i - dpsi * g_i)
        da = b / a11
        # the wheels alone (no IMU): least squares for (da, dpsi) together, for turn slip
        det = a11 * a22 - a12 * a12
        dpsi_wheels = (a11 * gr - a12 * fr) / det if det > 1e-12 else 0.0
        (cx, cy, cz), (rx0, ry0, rz0) = self._axle, self._R_axle
        # the mid-update attitude's x axis, the first column of frames.rotation_from_euler:
        # (cos h cos p, sin h cos p, -sin p)
        hm, pm = h0 + 0.5 * dpsi + self._heading_offset, 0.5 * (p0 + p1)
        cp = math.cos(pm)
        ex, ey, ez = math.cos(hm) * cp, math.sin(hm) * cp, -math.sin(pm)
        self._axle = (cx + ex * da, cy + ey * da, cz + ez * da)
        self._set_rotation()
        rx1, ry1, rz1 = self._R_axle
        # the origin (C less R c) moves by da e_x less the change of R c
        moved = ((ex * da - (rx1 - rx0)) * ex + (ey * da - (ry1 - ry0)) * ey + (ez * da - (rz1 - rz0)) * ez)
        self.last = OdometryIncrement(da, dpsi, dpsi_wheels, float(readings.t - prev.t), moved)
        if readings.visual_pose is not None:
            self.before_fix = self.estimate  # what the slip check compares the fix with
            self.correct(readings.visual_pose)
        return self.last

    def _rolling(self, steer: list) -> tuple[list, list, list]:
        """Each wheel's rolling direction (fx, fy) and rotation coefficient g = lever . f for
        the corner steering ``steer`` (lf, rf, lr, rr), as lists of Python numbers (the
        update's form; :meth:`directions` is the arrays): a middle wheel rolls along x."""
        fx, fy = [1.0] * 6, [0.0] * 6
        g = [row[0] for row in self._lever_rows]
        for (i, sign), angle in zip(self._corner_sign, steer):
            c, s = math.cos(sign * angle), math.sin(sign * angle)
            lx, ly = self._lever_rows[i]
            fx[i], fy[i], g[i] = c, s, lx * c + ly * s
        return fx, fy, g

    def correct(self, fix: VisualPose) -> None:
        """A visual-odometry fix replaces the position and re-bases the heading."""
        self._heading_offset = float(frames.wrap_angle(float(fix.heading) - self._attitude[0]))
        self._set_rotation()
        self._axle = _plus(np.asarray(fix.position, float).reshape(3).tolist(), self._R_axle)

    def _set_rotation(self) -> None:
        """``_R_axle``: R_site_rover of the estimate (Rz(h) Ry(p) Rx(r), as
        frames.rotation_from_euler) times C's place in the rover frame, written out."""
        h, p, r = self._attitude
        h += self._heading_offset
        ch, sh, cp, sp, cr, sr = math.cos(h), math.sin(h), math.cos(p), math.sin(p), math.cos(r), math.sin(r)
        x, y, z = self._axle_center
        # the rows of Rz Ry Rx applied to (x, y, z); Ry Rx (x, y, z) first
        u = cp * x + sp * (sr * y + cr * z)
        v = cr * y - sr * z
        w = -sp * x + cp * (sr * y + cr * z)
        self._R_axle = (ch * u - sh * v, sh * u + ch * v, w)

    @property
    def pitch_roll(self) -> tuple[float, float]:
        """The estimate's pitch and roll (the IMU's), without the rest of it."""
        return self._attitude[1], self._attitude[2]

    @property
    def estimate(self) -> PoseEstimate:
        """The rover-frame origin: C (at axle height) less the attitude times its lever."""
        h, p, r = self._attitude
        (cx, cy, cz), (rx, ry, rz) = self._axle, self._R_axle
        position = np.array([cx - rx, cy - ry, cz - rz])
        return PoseEstimate(position, float(frames.wrap_angle(h + self._heading_offset)), p, r)


# --- the executive ----------------------------------------------------------------------

@dataclass
class _Steer:
    target: np.ndarray
    then: "_Move | None" = None  # the move it prepares: motion while steering counts toward it
    start: np.ndarray | None = None
    t0: float = 0.0


@dataclass
class _Move:
    """A profiled move: ``rotate`` (progress from the IMU, rad) or linear (odometry, m)."""

    rotate: bool
    k: np.ndarray  # (6,) wheel rad per unit of progress
    target: float  # signed
    speed: float  # unit/s
    progress: float = 0.0  # measured: IMU heading change, or the estimate's travel
    profile: float = 0.0  # commanded so far
    wheel_ref: np.ndarray | None = None  # where each wheel should be now
    wheel_start: np.ndarray | None = None
    started: bool = False


@dataclass
class _Pause:
    duration: float
    vo: bool = False
    until: float | None = None


@dataclass
class _TurnTo:
    heading: float


@dataclass
class _Plan:
    target: np.ndarray
    tolerance: float
    step: float


@dataclass
class _AutoNav:
    """GOTO_WAYPOINT mode=autonav's re-check: look, vote, then a step (fsw_stubs.autonav)."""

    target: np.ndarray
    tolerance: float
    step: float | None


_DONE_REASON = {"DRIVE": Reason.DISTANCE_REACHED, "ARC": Reason.DISTANCE_REACHED, "TURN": Reason.HEADING_REACHED,
                "TURN_TO": Reason.HEADING_REACHED, "GOTO_WAYPOINT": Reason.WAYPOINT_REACHED,
                "WAIT": Reason.DURATION_ELAPSED}

#: The commands the executive runs.
COMMANDS = tuple(_DONE_REASON)


class MobilityExecutive:
    """The mobility executive (module docstring). Usage::

        exe = MobilityExecutive(geometry)
        exe.initialize(readings, position, heading)   # ground-localised start
        exe.start("DRIVE", {"distance": 1.0}, timeout, readings)
        while True:
            out = exe.step(readings)       # every 1/8 s
            ...apply out.steer, out.wheel_rates; advance to out.next_update at the latest...
            if out.status is not Status.RUNNING: break
    """

    def __init__(self, geometry: RoverGeometry | str | None = None, params: ExecutiveParams | None = None):
        if geometry is None or isinstance(geometry, str):
            geometry = load_rover(geometry or C.DEFAULT_ROVER)
        self.geometry = geometry
        self.params = params or DEFAULT_EXECUTIVE_PARAMS
        self.odometry = OdometryEstimator(geometry)
        self.visodom = False
        self.turn_rate = self.params.mobility.turn_rate_for(geometry)
        self._k_turn = kin.turn_wheel_rates(geometry, 1.0)
        margin = np.array([self.params.suspension_margin, -self.params.suspension_margin])
        self._stops = np.vstack([geometry.rocker_range, geometry.bogie_range]) + margin  # rocker l, r, bogie l, r
        self._steer_turn = kin.steering_for_turn(geometry)
        self._plan: deque = deque()
        self._name: str | None = None
        self._status = Status.DONE
        self._reason: Reason | None = None
        self._t_start = 0.0
        self._limit = math.inf
        self._limit_reason = Reason.TIMEOUT
        self._steer_cmd = np.zeros(4)
        self._hold_ref: np.ndarray | None = None
        self._wheel_integral = np.zeros(6)  # the wheel loop's integral term, rad/s
        self._servo_t: float | None = None  # time of the wheel loop's last update
        self._servo_ref: np.ndarray | None = None  # where the loop holds the wheels now
        self._primitives = 0
        self.vo_updates = 0
        self.odometry_distance = 0.0  # signed turn-centre travel of the current command, m
        self.wheel_heading = 0.0  # heading change the wheels imply in the current command, rad
        self.slip_limit: float | None = None  # the slip check's limit, armed (module docstring)
        self.vo_slips: list[float] = []  # slip measured at each fix of the current command
        self._fix_origin: np.ndarray | None = None  # the estimate at the last fix (or VO on), site x, y
        #: GOTO_WAYPOINT mode=autonav's onboard navigation (fsw_stubs.autonav.Navigator), set by
        #: the simulator that provides the hazard cameras' view; None: autonav is refused
        self.navigator = None

    # -- lifecycle --

    def set_visodom(self, on: bool, slip_limit: float | None = None) -> None:
        """VISODOM: visual odometry on or off, and the slip check's limit (None: not armed;
        only with VO on). The slip check measures from here."""
        if slip_limit is not None:
            slip_limit = float(slip_limit)
            if not (math.isfinite(slip_limit) and slip_limit > 0.0):
                raise ArgumentError(f"slip_limit must be finite and > 0, got {slip_limit!r}")
        self.visodom = bool(on)
        self.slip_limit = slip_limit if on else None
        self._fix_origin = self.estimate.position[:2].copy()

    def _slip_check(self, fix: VisualPose) -> Reason | None:
        """The slip a fix measures (module docstring); SLIP_LIMIT past the armed limit."""
        before = self.odometry.before_fix
        origin = self._fix_origin if self._fix_origin is not None else before.position[:2]
        self._fix_origin = np.asarray(fix.position, float)[:2].copy()
        travel = float(np.linalg.norm(before.position[:2] - origin))
        if travel < self.params.slip_check_min_distance:
            return None
        slip = float(np.linalg.norm(np.asarray(fix.position, float)[:2] - before.position[:2])) / travel
        self.vo_slips.append(slip)
        if self.slip_limit is not None and slip > self.slip_limit:
            return Reason.SLIP_LIMIT
        return None

    def initialize(self, readings: SensorReadings, position, heading: float) -> None:
        """Start dead reckoning at a known pose and hold the wheels and steering as they are
        (the wheel loop's integral, the load it carries, is kept)."""
        self.odometry.reset(readings, position, heading)
        self._fix_origin = self.estimate.position[:2].copy()
        self._steer_cmd = np.asarray(readings.steer, float).copy()
        self._rebase_hold(readings.wheel)

    @property
    def estimate(self) -> PoseEstimate:
        return self.odometry.estimate

    @property
    def status(self) -> Status:
        return self._status

    @property
    def reason(self) -> Reason | None:
        return self._reason

    def start(self, name: str, args: Mapping[str, Any], timeout: float | None, readings: SensorReadings) -> None:
        """Begin a command (``args`` in SI, as :class:`rehearsal.sequence.Command` holds them)."""
        name = str(name).upper()
        if name not in COMMANDS:
            raise ArgumentError(f"the mobility executive does not run {name}; it runs {', '.join(COMMANDS)}")
        p = self.params
        self._name, self._status, self._reason = name, Status.RUNNING, None
        self._plan.clear()
        self._primitives = 0
        self.vo_updates = 0
        self.vo_slips = []
        self.odometry_distance = 0.0
        self.wheel_heading = 0.0
        self._t_start = float(readings.t)
        self._rebase_hold(readings.wheel)
        steer_now = np.asarray(readings.steer, float)
        if name in ("DRIVE", "ARC"):
            radius = math.inf if name == "DRIVE" else float(args["radius"])
            length = float(args["distance"] if name == "DRIVE" else args["length"])
            self._plan.extend(self._linear(radius, length))
        elif name == "TURN":
            self._plan.extend(self._rotate(float(args["angle"])))
        elif name == "TURN_TO":
            self._plan.append(_TurnTo(float(args["heading"])))
        elif name == "GOTO_WAYPOINT" and args.get("mode") == "autonav":
            if self.navigator is None:
                raise ArgumentError("GOTO_WAYPOINT mode=autonav needs the executive's navigator (the hazard "
                                    "cameras' map: fsw_stubs.autonav.Navigator)")
            step = args.get("step")
            self._plan.append(_AutoNav(np.array([float(args["x"]), float(args["y"])]), float(args["tolerance"]),
                                       None if step is None else float(step)))
        elif name == "GOTO_WAYPOINT":
            step = args.get("step")
            step = p.waypoint_step if step is None else float(step)
            self._plan.append(_Plan(np.array([float(args["x"]), float(args["y"])]), float(args["tolerance"]), step))
        elif name == "WAIT":
            self._plan.append(_Pause(float(args["duration"])))
        nominal = self._nominal_duration(name, args, steer_now)
        if timeout is not None:
            self._limit, self._limit_reason = float(timeout), Reason.TIMEOUT
        else:
            self._limit = p.limit_factor * nominal + p.limit_floor
            self._limit_reason = Reason.EXECUTIVE_LIMIT

    def _nominal_duration(self, name, args, steer_now) -> float:
        """A generous nominal duration (s), for the executive's own limit: steering, motion
        at the nominal rates and, with visual odometry, its updates."""
        p, mp = self.params, self.params.mobility
        steer = float(np.max(np.abs(self._steer_turn - steer_now))) / mp.steer_rate
        vo = p.vo_update_time if self.visodom else 0.0
        if name in ("DRIVE", "ARC"):
            length = abs(float(args["distance"] if name == "DRIVE" else args["length"]))
            speed = mp.drive_speed if name == "DRIVE" else kin.arc_speed(self.geometry, float(args["radius"]), mp)
            return steer + length / speed + vo * math.ceil(length / p.vo_max_step)
        if name in ("TURN", "TURN_TO"):
            return steer + math.pi / self.turn_rate + vo * math.ceil(math.pi / p.vo_max_turn)
        if name == "GOTO_WAYPOINT":
            est = self.estimate.position
            d = math.hypot(float(args["x"]) - est[0], float(args["y"]) - est[1])
            step = min(float(args.get("step") or p.waypoint_step), p.vo_max_step if self.visodom else math.inf)
            updates = math.ceil(d / step) + math.ceil(math.pi / p.vo_max_turn) + 2
            if args.get("mode") == "autonav" and self.navigator is not None:  # looks; detours (x2)
                looks = 2 * math.ceil(d / self.navigator.params.step_length) + 2
                return 4.0 * steer + 2.0 * d / mp.drive_speed + math.pi / self.turn_rate + \
                    looks * self.navigator.params.look_time
            return 4.0 * steer + d / mp.drive_speed + math.pi / self.turn_rate + vo * updates
        return float(args.get("duration", 0.0))

    # -- plans --

    def _vo_pause(self) -> list:
        return [_Pause(self.params.vo_update_time, vo=True)] if self.visodom else []

    def _chunks(self, total: float, limit: float) -> list[float]:
        if not self.visodom or abs(total) <= limit:
            return [total]
        n = math.ceil(abs(total) / limit)
        return [total / n] * n

    def _linear(self, radius: float, length: float) -> list:
        """Phases of a DRIVE (radius inf) or ARC: steer, then the move (in VO steps)."""
        if abs(length) <= self.params.distance_tolerance:
            return []
        geo = self.geometry
        k = kin.wheel_rates(geo, radius, 1.0)
        speed = kin.arc_speed(geo, radius, self.params.mobility)  # the fastest wheel at drive_speed
        phases = []
        for part in self._chunks(length, self.params.vo_max_step):
            phases += [_Move(False, k, part, speed), *self._vo_pause()]
        return [_Steer(kin.steering_for_arc(geo, radius), phases[0]), *phases]

    def _rotate(self, angle: float) -> list:
        """Phases of a turn in place: steer, then the turn (in VO steps)."""
        if abs(angle) <= self.params.heading_tolerance:
            return []
        phases = []
        for part in self._chunks(angle, self.params.vo_max_turn):
            phases += [_Move(True, self._k_turn, part, self.turn_rate), *self._vo_pause()]
        return [_Steer(self._steer_turn.copy(), phases[0]), *phases]

    # -- the update --

    def step(self, readings: SensorReadings) -> ActuatorCommands:
        """One update: odometry, safety checks, the active phase; the servo commands."""
        inc = self.odometry.update(readings)
        if self._status is not Status.RUNNING:
            return self._hold(readings, "idle", status=self._status, reason=self._reason)
        if readings.visual_pose is not None and self._slip_check(readings.visual_pose) is Reason.SLIP_LIMIT:
            self.vo_updates += 1  # the fix that measured it
            return self._finish(readings, Status.STOPPED, Reason.SLIP_LIMIT)
        self.odometry_distance += inc.forward
        self.wheel_heading += inc.wheel_heading
        head = self._plan[0] if self._plan else None
        # the body's motion while steering counts toward the move the steering prepares
        move = head.then if isinstance(head, _Steer) and head.start is not None else head
        if isinstance(move, _Move) and (move.started or move is not head):
            move.progress += inc.heading if move.rotate else inc.origin_forward
        stop = self._safety(readings)
        if stop is not None:
            return self._finish(readings, Status.STOPPED, stop)
        while self._plan:
            phase = self._plan[0]
            out = self._run_phase(phase, readings)
            if isinstance(out, Reason):
                return self._finish(readings, Status.STOPPED, out)
            if isinstance(out, list):  # a planner: replace it by the phases it planned
                self._plan.popleft()
                self._plan.extendleft(reversed(out))
                continue
            if out is not None:
                deadline = self._t_start + self._limit
                return replace(out, next_update=deadline) if out.next_update > deadline else out
            self._plan.popleft()
        return self._finish(readings, Status.DONE, _DONE_REASON[self._name])

    def hold(self, readings: SensorReadings) -> ActuatorCommands:
        """Commands that hold the wheels and steering, with no command running (the
        odometry keeps integrating)."""
        self.odometry.update(readings)
        return self._hold(readings, "idle", status=self._status, reason=self._reason)

    def _safety(self, r: SensorReadings) -> Reason | None:
        p = self.params
        if r.t - self._t_start >= self._limit - 1e-9:
            return self._limit_reason
        pitch, roll = self.odometry.pitch_roll  # the estimate's
        if math.acos(max(-1.0, min(1.0, math.cos(pitch) * math.cos(roll)))) > p.tilt_limit:
            return Reason.TILT_LIMIT
        angles = np.asarray(r.rocker, float).tolist() + np.asarray(r.bogie, float).tolist()
        for a, (lo, hi) in zip(angles, self._stops.tolist()):
            if a <= lo or a >= hi:
                return Reason.SUSPENSION_LIMIT
        return None

    def _finish(self, r: SensorReadings, status: Status, reason: Reason) -> ActuatorCommands:
        self._status, self._reason = status, reason
        self._plan.clear()
        self._rebase_hold(r.wheel)
        return self._hold(r, "idle", status=status, reason=reason)

    def _hold(self, r: SensorReadings, phase: str, until: float | None = None, vo: bool = False,
              status: Status = Status.RUNNING, reason: Reason | None = None) -> ActuatorCommands:
        if self._hold_ref is None:
            self._rebase_hold(r.wheel)
        rates = self._servo(self._hold_ref, np.asarray(r.wheel, float), r.t)
        nxt = r.t + self.params.period if until is None else until
        return ActuatorCommands(self._steer_cmd.copy(), rates, status, reason, phase, True, vo, nxt)

    def _rebase_hold(self, wheels) -> None:
        """Hold the wheels where they are now. Bumpless: the loop's standing error
        against its previous reference moves into the integral (``I += K e``, clamped), so
        the commanded rates do not jump and a wheel carrying a load (a slope) does not
        roll back by the error the P term was holding it with."""
        p = self.params
        wheels = np.asarray(wheels, float)
        if self._servo_ref is not None and p.wheel_integral_gain > 0.0:
            lim = p.wheel_integral_limit
            self._wheel_integral = np.clip(
                self._wheel_integral + p.wheel_position_gain * (self._servo_ref - wheels), -lim, lim)
        self._hold_ref = wheels.copy()
        self._servo_ref = self._hold_ref

    def _servo(self, ref: np.ndarray, wheels: np.ndarray, t: float, along: np.ndarray | None = None) -> np.ndarray:
        """The wheel position loop's correction (rad/s): ``K e + I`` with ``e = ref - wheels``
        and ``I`` the integral of ``Ki e`` (clamped to ``wheel_integral_limit``) over the
        time since the last update (at most one period: a skipped pause adds nothing).

        In a move (``along`` = its ``k``) only the part of ``e`` along ``k`` is integrated:
        the common lag that the move's end sees; each wheel's own departure from it (a
        wheel climbing a rock) stays with the P term, as before the integral. Held, every
        wheel's error is. The integral is the load the wheels carry: it survives the
        re-basing of a hold (:meth:`_rebase_hold`), so a wheel held on a slope does not
        roll back when a command starts or ends."""
        p = self.params
        e = np.asarray(ref, float) - wheels
        dt = p.period if self._servo_t is None else min(max(float(t) - self._servo_t, 0.0), p.period)
        self._servo_t = float(t)
        self._servo_ref = ref
        if p.wheel_integral_gain > 0.0:
            lim = p.wheel_integral_limit
            ei = e if along is None else along * float(along @ e) / float(along @ along)
            # np.clip, without its dispatch (~4 us of an update)
            self._wheel_integral = np.minimum(np.maximum(self._wheel_integral + p.wheel_integral_gain * dt * ei, -lim), lim)
        return p.wheel_position_gain * e + self._wheel_integral

    def _run_phase(self, phase, r: SensorReadings):
        """The commands of the active phase, None when it is complete, or a stop Reason."""
        if isinstance(phase, _Steer):
            return self._steer_phase(phase, r)
        if isinstance(phase, _Move):
            return self._move_phase(phase, r)
        if isinstance(phase, _Pause):
            if phase.until is None:
                phase.until = r.t + phase.duration
                self._rebase_hold(r.wheel)
            if r.t >= phase.until - 1e-9:
                self.vo_updates += int(phase.vo and r.visual_pose is not None)
                return None
            return self._hold(r, "visodom" if phase.vo else "wait", until=phase.until, vo=phase.vo)
        if isinstance(phase, _TurnTo):
            return self._turn_to_phase(phase)
        if isinstance(phase, _Plan):
            return self._plan_phase(phase)
        if isinstance(phase, _AutoNav):
            return self._autonav_phase(phase)
        raise TypeError(phase)

    def _steer_phase(self, phase: _Steer, r: SensorReadings):
        p = self.params
        meas = np.asarray(r.steer, float)
        if phase.start is None:
            phase.start, phase.t0 = self._steer_cmd.copy(), float(r.t)
            self._rebase_hold(r.wheel)
        delta = phase.target - phase.start
        slew = float(np.max(np.abs(delta))) / p.mobility.steer_rate
        reach = p.mobility.steer_rate * (r.t - phase.t0 + p.period)  # where the ramp is at the next update
        self._steer_cmd = phase.start + np.clip(delta, -reach, reach)
        if reach >= np.max(np.abs(delta)) and np.max(np.abs(meas - phase.target)) <= p.steer_tolerance:
            self._steer_cmd = phase.target.copy()
            return None
        if r.t - phase.t0 > slew + p.steer_settle_timeout:
            return Reason.STEERING_FAULT
        return self._hold(r, "steer")

    def _move_phase(self, m: _Move, r: SensorReadings):
        """Profile the wheels toward the target. ``lag`` is how far the wheels trail the
        profile (their least-squares progress along ``k``); each update's profile step is
        what is left once the wheels catch up, so the move ends on the measured progress
        whatever the wheels' slip or the lever between wheels and rover-frame origin."""
        p = self.params
        wheels = np.asarray(r.wheel, float)
        tol = p.heading_tolerance if m.rotate else p.distance_tolerance
        if not m.started:
            m.started, m.wheel_ref, m.wheel_start = True, wheels.copy(), wheels.copy()
        remaining = m.target - m.progress
        if abs(remaining) <= tol:
            self._hold_ref = m.wheel_ref.copy()
            return None
        T = p.period
        lag = m.profile - float(m.k @ (wheels - m.wheel_start)) / float(m.k @ m.k)
        delta = min(max(remaining - lag, -m.speed * T), m.speed * T)  # np.clip, on floats
        rates = m.k * delta / T + self._servo(m.wheel_ref, wheels, r.t, m.k)
        m.wheel_ref = m.wheel_ref + m.k * delta
        self._servo_ref = m.wheel_ref  # where the wheels should be at the next update
        m.profile += delta
        return ActuatorCommands(self._steer_cmd.copy(), rates, Status.RUNNING, None,
                                "turn" if m.rotate else "drive", False, False, r.t + T)

    def _turn_to_phase(self, phase: _TurnTo):
        """TURN_TO: turn by the estimated heading error (in VO steps), then re-check."""
        p = self.params
        remaining = float(frames.wrap_angle(phase.heading - self.estimate.heading))
        if abs(remaining) <= p.heading_tolerance:
            return None
        if self._primitives >= p.max_waypoint_primitives:
            return Reason.STEP_LIMIT
        self._primitives += 1
        if self.visodom:
            remaining = float(np.clip(remaining, -p.vo_max_turn, p.vo_max_turn))
        return [*self._rotate(remaining), phase]

    def _plan_phase(self, g: _Plan):
        """GOTO_WAYPOINT: the next directed-mode primitive from the estimate, then re-check."""
        p = self.params
        step = min(g.step, p.vo_max_step) if self.visodom else g.step
        prim = next_waypoint_primitive(self.estimate.planar, g.target, g.tolerance, step=step,
                                       turn_threshold=p.turn_threshold)
        if prim[0] == "done":
            return None
        if self._primitives >= p.max_waypoint_primitives:
            return Reason.STEP_LIMIT
        self._primitives += 1
        phases = self._rotate(prim[1]) if prim[0] == "turn" else self._linear(math.inf, prim[1])
        return [*phases, g]

    def _autonav_phase(self, g: _AutoNav):
        """GOTO_WAYPOINT mode=autonav: done within the tolerance (by the estimate); else look
        and vote (the navigator), then the chosen step, a hold for the look's processing,
        and the re-check. No traversable arc stops the command (NO_PATH)."""
        est = self.estimate
        if math.hypot(*(est.position[:2] - g.target)) <= g.tolerance:
            return None
        nav = self.navigator
        if self._primitives >= nav.params.max_looks:
            return Reason.STEP_LIMIT
        self._primitives += 1
        decision = nav.decide(est.planar, g.target, step=g.step)
        if decision.candidate is None:
            return Reason.NO_PATH
        phases = [_Pause(nav.params.look_time)]
        for name, args in decision.candidate.primitives():
            if name == "TURN":
                phases += self._rotate(float(args["angle"]))
            else:
                phases += self._linear(float(args.get("radius", math.inf)),
                                       float(args["distance"] if name == "DRIVE" else args["length"]))
        return [*phases, g]
