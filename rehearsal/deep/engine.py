"""Deep-sim: the MER rover in a MuJoCo contact simulation on the rehearsal terrain,
driven in closed loop by the flight-software mobility executive (seed, section 2.4
and Fig. 3, "verification mode").

The model is the one quick-sim checks against (:func:`rehearsal.model.scene.build_model`:
the same MJCF, the terrain as the height field ``terrain``). Each 1/8 s (MER's pose
update rate) the simulator reads the rover's sensors (:class:`RoverPhysics`: the IMU
quaternion sensor ``imu_quat``, steering, wheel, rocker and bogie encoders from
``qpos``), hands them to :class:`fsw_stubs.mobility.MobilityExecutive`, applies the
servo commands it returns (steering position targets, wheel rates) and steps the
physics until the next update. The executive decides when a command ends (distance
or heading reached, timeout, tilt, suspension limit); the simulator reports the
truth: :class:`DeepOutcome` with the end pose (``frames.site_pose_from_mj`` on the
``rover_frame`` site, suspension from ``qpos``), the duration, the measured slip, the
wheel contacts and RoverState samples at 8 Hz.

Slip (MER's convention: 100 % = no progress, > 100 % = sliding back). With ``s_odo``
the turn centre's travel by wheel odometry and ``s_true`` the true displacement of the
turn centre projected, update by update, on the rover's x axis,
``slip = 1 - s_true / s_odo`` (0 when the wheels rolled less than 1 cm: turns, waits);
``heading_slip = 1 - dpsi_true / dpsi_wheels`` with ``dpsi_wheels`` the heading change the
wheel rotations alone imply (0 when they imply less than 1 deg).

Instability (a MuJoCo warning, a non-finite state, the body faster than
``max_speed``/``max_spin`` or below the terrain) ends the command with status
``"unstable"`` and a SIM_UNSTABLE alert; the samples so far are kept and the end pose
is the last good one. The simulator then refuses further commands (each returns at
once, unstable) until :meth:`DeepSim.reset`.

Rests. While the executive holds the wheels for longer than an update (WAIT, a
visual-odometry update) and the rover is at rest, the clock jumps to the end of the
pause instead of integrating a motionless rover; those pauses carry one sample at
each end instead of 8 Hz samples.

Other commands. ``DeepSim.handlers`` maps command names to callables
``handler(command) -> DeepOutcome``; mobility commands, WAIT and VISODOM are built in,
and everything else passes through with zero duration, the arm and heads held by
their position servos where they are. The arm's deep-sim
(:func:`rehearsal.deep.arm.install`) plugs in there: its handler runs the IDD
controller through :meth:`DeepSim.simulate`, returning
:class:`fsw_stubs.mobility.ActuatorCommands` whose ``ctrl`` names the arm actuators,
and registers its servo feed-forward in ``DeepSim.update_hooks`` (run before every
physics advance).

Contact settings and their measurements: :mod:`rehearsal.deep.contact`; the wheels'
local ground (planes fitted to the height map under each wheel, placed twice per update
in :meth:`DeepSim._advance`): :mod:`rehearsal.deep.local_ground`; the other parts'
height-field pairs, switched off at each placement while a part is out of reach of the
field: :mod:`rehearsal.deep.part_gate`; the parking brake:
:mod:`rehearsal.deep.physics`; quick against deep: :mod:`rehearsal.deep.compare`.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable, Mapping

import mujoco
import numpy as np

from fsw_stubs import mobility as fsw
from fsw_stubs.visodom import VisodomParams, VisualOdometer
from rehearsal import alerts as A
from rehearsal.alerts import AlertThresholds, Code
from rehearsal.deep.collisions import CollisionWatch
from rehearsal.deep.contact import (
    DEFAULT_CONTACT,
    ContactSettings,
    build_deep_model,
)
from rehearsal.deep.local_ground import LocalGround
from rehearsal.deep.part_gate import TerrainGate
from rehearsal.deep.physics import RoverPhysics
from rehearsal.deep.soil import load_soil
from rehearsal.deep.traction import SoilTraction, wheel_size
from rehearsal.errors import ArgumentError, SimulationError
from rehearsal.kinematics import arm
from rehearsal.kinematics.settle import settle
from rehearsal.model import constants as C
from rehearsal.model import frames
from rehearsal.model.rover import load_rover
from rehearsal.model.terrain import Terrain
from rehearsal.state import Pose, RoverState

#: The sensors are read once per update, after the advance's last forward pass: the steps
#: before it skip them (the IMU quaternion and gyro are computed in mj_step1; the unread
#: accelerometer, an mj_step2 sensor that needs MuJoCo's post-constraint pass of every
#: body, is not computed at all). Measured: ~4 us of ~60 a step.
_NO_SENSORS = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)

# --- parameters ---------------------------------------------------------------------------

@dataclass(frozen=True)
class DeepSimParams:
    contact: ContactSettings = DEFAULT_CONTACT
    executive: fsw.ExecutiveParams = fsw.DEFAULT_EXECUTIVE_PARAMS
    #: reset(): the settled rover is placed this high (m) and left this long (s), wheels
    #: held, to find its contacts. ESTIMATE: a few mm covers the disk-vs-shape and
    #: bilinear-vs-triangle differences; 1 s lets the suspension come to rest.
    drop_clearance: float = 0.002
    settle_time: float = 1.0
    #: Instability bounds: 100x the 5 cm/s top speed, a spin no tip-over reaches (ESTIMATE).
    max_speed: float = 5.0
    max_spin: float = 20.0
    #: At rest (the clock may jump through a pause): body speed and spin below these.
    rest_speed: float = 2e-4
    rest_spin: float = 1e-3
    #: The visual-odometry sensor (fsw_stubs.visodom; None: the rover's defaults).
    visodom: VisodomParams | None = None
    #: Wheels rolling less than this (m, rad) leave slip at 0.
    slip_min_distance: float = 0.01
    slip_min_turn: float = math.radians(1.0)
    #: Parking brake (module docstring, "Parked"): MuJoCo noslip iterations while the
    #: executive holds the wheels with the steering still (0: none). ESTIMATE, measured on
    #: a 15 deg plane, 120 s held (headings -45 and 90): 1 iteration leaves 0.26 mm of
    #: creep, 2 to 100 0.02 mm, none 11-18 mm; 5 (2.5x what sufficed) for margin on
    #: steeper and rougher ground, at no measurable cost over 2.
    park_noslip_iterations: int = 5

    def __post_init__(self):
        if not (isinstance(self.park_noslip_iterations, (int, np.integer)) and self.park_noslip_iterations >= 0):
            raise ArgumentError(f"park_noslip_iterations must be an integer >= 0, got {self.park_noslip_iterations!r}")


DEFAULT_DEEPSIM_PARAMS = DeepSimParams()

#: Commands whose terrain contacts of non-wheel parts are COLLISION (rehearsal.deep.collisions):
#: the mobility commands; an instrument on its target in IDD_PLACE is the intended touch.
WATCHED_COMMANDS = frozenset({"DRIVE", "ARC", "TURN", "TURN_TO", "GOTO_WAYPOINT"})


# --- outcomes ------------------------------------------------------------------------------

@dataclass(frozen=True)
class DeepOutcome:
    """One command in deep-sim. Times are from the command's start (the engine offsets
    them); poses are the truth; ``estimate`` is what the executive believed at the end."""

    command_index: int
    name: str
    status: str  # "done" | "stopped" | "unstable" | "skipped"
    reason: str | None
    end_pose: Pose
    duration: float
    slip: float
    heading_slip: float
    odometry_distance: float  # m, turn centre, wheel odometry
    actual_distance: float  # m, turn centre, truth along the rover's x axis
    estimate: tuple  # (x, y, heading) of the executive at the end
    wheel_contacts: tuple  # (6,) bool at the end, LF LM LR RF RM RR
    contact_fraction: tuple  # (6,) fraction of samples in contact
    states: tuple  # RoverState samples, 8 Hz (pauses: their ends)
    alerts: tuple
    unstable: bool = False
    details: Mapping = field(default_factory=dict)

    @property
    def samples(self) -> tuple:
        return self.states

    @property
    def end(self) -> RoverState:
        return self.states[-1]


# --- the simulator -------------------------------------------------------------------------

class DeepSim:
    """The deep-sim rover: ``reset(start)`` then ``run(command)`` per command."""

    def __init__(self, terrain, rover: str = C.DEFAULT_ROVER, *, seed: int | None = None,
                 params: DeepSimParams | None = None, thresholds: AlertThresholds | None = None,
                 soil="rigid"):
        self.terrain = Terrain.load(terrain)
        self.rover = rover
        self.geometry = load_rover(rover)
        self.params = params or DEFAULT_DEEPSIM_PARAMS
        self.thresholds = thresholds or AlertThresholds()
        self.model = build_deep_model(self.terrain, rover, self.params.contact)
        self.data = mujoco.MjData(self.model)
        self._opt = self.model.opt  # bound once: each ``model.opt`` makes a new wrapper
        self.collision_watch = CollisionWatch(self.model)
        self.physics = RoverPhysics(self.model, self.data, self.geometry,
                                    park_noslip_iterations=self.params.park_noslip_iterations)
        #: the wheels' local ground (rehearsal.deep.local_ground), None on the height field
        self.ground: LocalGround | None = None
        if self.params.contact.wheel_ground == "local":
            radius, width = wheel_size(self.model)
            wheel = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, C.WHEEL_GEOMS[0])
            shape = int(self.model.geom_type[wheel])
            self.ground = LocalGround(self.model, self.data, self.terrain, radius,
                                      every=self.params.contact.ground_update_steps,
                                      width=0.0 if shape == mujoco.mjtGeom.mjGEOM_SPHERE else width,
                                      ellipsoid=shape == mujoco.mjtGeom.mjGEOM_ELLIPSOID,
                                      hold=self.params.contact.ground_hold)
            self.physics.set_ground(self.ground)
        #: the non-wheel parts' height-field pairs, on only within reach (rehearsal.deep.part_gate)
        self.gate: TerrainGate | None = None
        if self.ground is not None and self.params.contact.part_gate:
            self.gate = TerrainGate(self.model, self.data, self.physics.terrain_geom,
                                    np.flatnonzero(self.collision_watch.parts), self.physics.body)
            self.physics.gate = self.gate
        #: the wheel-soil model (rehearsal.deep.soil); rigid: MuJoCo's Coulomb contact alone
        self.soil = load_soil(soil)
        self.traction: SoilTraction | None = None
        if not self.soil.rigid:
            r, b = wheel_size(self.model)
            self.traction = SoilTraction(self.model, self.data, self.soil, r, b, self.physics.wheel_geoms,
                                         np.flatnonzero(self.physics.is_ground))
            self.traction.engage(True)
            self.physics.traction = self.traction
        self.executive = fsw.MobilityExecutive(self.geometry, self.params.executive)
        self.rng = np.random.default_rng(0 if seed is None else seed)
        self.visual_odometer = VisualOdometer(self.params.visodom or VisodomParams.for_rover(rover), rng=self.rng)
        self.unstable: str | None = None
        self.steps = 0
        self.handlers: dict[str, Callable] = {name: self._mobility for name in fsw.COMMANDS}
        self.handlers["VISODOM"] = self._visodom
        #: callables ``hook(data)`` run before every physics advance (reset's settling too),
        #: e.g. the arm's gravity feed-forward (rehearsal.deep.arm)
        self.update_hooks: list[Callable[[mujoco.MjData], None]] = []
        #: ``progress(command, elapsed_s)``, called at every controller update of a command with
        #: the sim time since it started (e.g. a terminal progress line); None: none
        self.progress: Callable[[object, float], None] | None = None
        self._reset = False

    # -- lifecycle --

    def reset(self, start=(0.0, 0.0, 0.0), *, steer=None, idd=None) -> RoverState:
        """Place the rover at rest at ``start`` = (x, y, heading) (or a StartPose / Pose):
        settled by :func:`rehearsal.kinematics.settle.settle`, dropped ``drop_clearance``, left
        ``settle_time`` s with the wheels held; the executive's estimate starts at the
        resulting true pose. The clock restarts at 0."""
        x, y, heading = _planar(start)
        if idd is None:
            idd = _stow()
        res = settle(self.terrain, x, y, heading, rover=self.geometry, steer=steer)
        self.physics.place(res, lift=self.params.drop_clearance, idd=idd)
        self.settled = res
        self.unstable = None
        mujoco.mj_step1(self.model, self.data)
        r = self.physics.readings()
        self.executive = fsw.MobilityExecutive(self.geometry, self.params.executive)
        self.executive.initialize(r, res.position, heading)
        T = self.params.executive.period
        while self.data.time < self.params.settle_time - 1e-9:
            self.physics.apply(self.executive.hold(r))
            self._advance(T)
            problem = self.physics.problem()
            if problem:
                self.unstable = f"settling at the start: {problem}"
                break
            r = self.physics.readings()
        self.data.time = 0.0
        r = self.physics.readings()
        pose = self.physics.pose()
        self.executive.initialize(r, pose.position, pose.heading)
        self.visual_odometer.reset(pose.position)
        self._reset = True
        self.start_offset = float(np.linalg.norm(pose.position - np.asarray(res.position)))
        return self.physics.state(0.0, -1)

    def pose(self) -> Pose:
        return self.physics.pose()

    def state(self, command_index: int = -1) -> RoverState:
        return self.physics.state(self.data.time, command_index)

    @property
    def visodom(self) -> bool:
        return self.executive.visodom

    # -- commands --

    def run(self, command) -> DeepOutcome:
        """Simulate one parsed :class:`rehearsal.sequence.Command`; never raises for a
        physics failure (the outcome is flagged unstable)."""
        if not self._reset:
            self.reset()
        if self.unstable:
            return self._refused(command)
        handler = self.handlers.get(command.name, self._pass_through)
        try:
            return handler(command)
        except SimulationError as exc:
            self.unstable = str(exc)
            return self._refused(command)

    def _mobility(self, command) -> DeepOutcome:
        exe = self.executive
        mujoco.mj_step1(self.model, self.data)
        r = self.physics.readings()
        autonav = command.name == "GOTO_WAYPOINT" and command.args.get("mode") == "autonav"
        if autonav:
            exe.navigator = self.navigator()
            first = len(exe.navigator.decisions)
        exe.start(command.name, command.args, command.timeout, r)
        out = self.simulate(command, exe.step, first=r)
        if autonav:
            out.details["arcs"] = [d.to_dict() for d in exe.navigator.decisions[first:]]
        hazard = None if out.unstable else self._hazard_crossing(command, out)
        if hazard is not None:
            from dataclasses import replace

            out = replace(out, alerts=(*out.alerts, hazard))
        return out

    def navmap(self):
        """The full navigation map of the terrain (fsw_stubs.nav.NavMap), built on first use."""
        if getattr(self, "_navmap", None) is None:
            from fsw_stubs.nav import NavMap

            self._navmap = NavMap.from_terrain(self.terrain)
        return self._navmap

    def navigator(self):
        """AutoNav's onboard map and vote (fsw_stubs.autonav.Navigator), built on first use and
        kept across commands and resets; the hazard cameras look from the rover's true pose."""
        if getattr(self, "_navigator", None) is None:
            from fsw_stubs.autonav import Navigator

            def true_pose():
                p = self.physics.pose()
                return p.position, p.heading, p.pitch, p.roll

            self._navigator = Navigator(self.terrain, self.geometry, full=self.navmap(), pose_source=true_pose)
        return self._navigator

    def _hazard_crossing(self, command, out):
        """HAZARD where a wheel (its centre and the two edges of its tread, across the rover)
        first enters a hazard cell of the full navigation map, as quick-sim checks."""
        states = [s for s in out.states if s.wheel_centers is not None]
        if len(states) < 2:
            return None
        centers = np.array([s.wheel_centers for s in states], float)[..., :2]  # (N, 6, 2)
        heading = np.array([s.pose.heading for s in states])
        across = 0.5 * self.geometry.wheel_width * np.stack([-np.sin(heading), np.cos(heading)], axis=1)[:, None]
        hit = self.navmap().first_hazard(np.concatenate([centers, centers + across, centers - across], axis=1))
        if hit is None:
            return None
        s = states[hit.sample]
        wheel = C.WHEELS[hit.point % len(C.WHEELS)].upper()
        return A.error(Code.HAZARD, command, f"{command.name} drives wheel {wheel} over a hazard cell of the "
                       f"navigation map at x={hit.x:.2f} m, y={hit.y:.2f} m ({hit.describe()}) in deep-sim, "
                       f"{s.t:.0f} s into the command, the rover at x={s.pose.position[0]:.2f} m, "
                       f"y={s.pose.position[1]:.2f} m", float(s.t))

    def _visodom(self, command) -> DeepOutcome:
        self.executive.set_visodom(command.args["mode"] == "on", command.args.get("slip_limit"))
        self.visual_odometer.reset(self.physics.pose().position)
        return self._instant(command, "done", {"visodom": command.args["mode"]})

    def _pass_through(self, command) -> DeepOutcome:
        return self._instant(command, "skipped", {"note": f"{command.name} is not simulated in deep-sim; "
                                                          "the arm and heads hold where they are"})

    def _instant(self, command, status: str, details: dict) -> DeepOutcome:
        mujoco.mj_step1(self.model, self.data)
        s = self.physics.state(0.0, command.index)
        contacts = tuple(bool(c) for c in s.in_contact)
        est = self.executive.estimate
        return DeepOutcome(command.index, command.name, status, None, s.pose, 0.0, 0.0, 0.0, 0.0, 0.0,
                           est.planar, contacts, tuple(float(c) for c in contacts), (s,), (), False, details)

    def _refused(self, command) -> DeepOutcome:
        pose = self.physics.pose() if np.all(np.isfinite(self.data.qpos)) else Pose(np.full(3, np.nan), 0, 0, 0)
        s = RoverState(0.0, pose, command.index)
        alert = A.error(Code.SIM_UNSTABLE, command, f"deep-sim did not run {command.name}: it became unstable "
                        f"earlier ({self.unstable}); reset it to go on")
        return DeepOutcome(command.index, command.name, "unstable", "unstable", pose, 0.0, 0.0, 0.0, 0.0, 0.0,
                           (float("nan"),) * 3, (False,) * 6, (0.0,) * 6, (s,), (alert,), True,
                           {"problem": self.unstable})

    # -- the closed loop --

    def _advance(self, duration: float) -> None:
        """Integrate ``duration`` s (at least one step) and leave the forward pass done."""
        m, d, opt = self.model, self.data, self._opt
        n = max(1, int(round(duration / opt.timestep)))
        for hook in self.update_hooks:
            hook(d)
        tr = self.traction
        ground, gate = self.ground, self.gate
        flags = opt.disableflags
        opt.disableflags = flags | _NO_SENSORS
        try:
            if tr is not None and tr.engaged:
                # the soil's forces change with the state: every step, from its forward pass
                for k in range(n):
                    tr.apply()
                    mujoco.mj_step2(m, d)
                    tr.measure_loads()
                    if ground is not None and k % ground.every == 0:
                        ground.update()
                        if gate is not None:
                            gate.update(ground.every)
                    if k < n - 1:
                        mujoco.mj_step1(m, d)
            else:
                mujoco.mj_step2(m, d)
                if ground is None:
                    if n > 1:
                        mujoco.mj_step(m, d, nstep=n - 1)
                else:
                    # the planes follow the wheels: placed every ``ground_update_steps`` steps
                    # before the step's collision (rehearsal.deep.local_ground) (the advance
                    # makes n collision passes: n - 1 in full steps, the last in mj_step1)
                    every, c = ground.every, 0
                    while c < n:
                        ground.update()
                        if gate is not None:
                            gate.update(every)
                        full = min(every, n - 1 - c)
                        if full > 0:
                            mujoco.mj_step(m, d, nstep=full)
                        c += every
        finally:
            opt.disableflags = flags
        mujoco.mj_step1(m, d)  # with the sensors: the readings are of this state
        self.steps += n

    def _visual_fix(self) -> fsw.VisualPose | None:
        """The VO sensor's fix of the true pose (None: the update did not converge)."""
        pose = self.physics.pose()
        return self.visual_odometer.fix(pose.position, pose.heading)

    def _on_map(self, s: RoverState) -> bool:
        """Every wheel centre of ``s`` on the terrain map, edges included."""
        return self.terrain.contains_all(s.wheel_centers if s.wheel_centers is not None else s.pose.position[None])

    def _check(self) -> str | None:
        problem = self.physics.problem()
        if problem:
            return problem
        v, w = self.physics.speed()
        if v > self.params.max_speed or w > self.params.max_spin:
            return f"the rover moves at {v:.2f} m/s, spins at {w:.2f} rad/s (t = {self.data.time:.3f} s)"
        if self.data.qpos[self.physics.root_q + 2] < self.physics.minimum_z:
            return f"the rover fell through the terrain (t = {self.data.time:.3f} s)"
        return None

    def simulate(self, command, step: Callable[[fsw.SensorReadings], fsw.ActuatorCommands], *,
                 first: fsw.SensorReadings | None = None) -> DeepOutcome:
        """Run a controller in closed loop until it reports DONE or STOPPED (or the physics
        fails): every update, readings -> ``step`` -> servo commands -> physics to the next
        update (at most 1/8 s; a held pause at rest jumps to its end)."""
        p, phys, d = self.params, self.physics, self.data
        T, dt = p.executive.period, float(self.model.opt.timestep)
        wall0, steps0 = time.perf_counter(), self.steps
        t0 = float(d.time)
        if first is None:
            mujoco.mj_step1(self.model, d)
            first = phys.readings()
        r = first
        states = [phys.state(0.0, command.index)]
        in_contact = [states[0].in_contact]
        c_prev, x_prev, h_prev = phys.turn_center_site(), phys.forward_axis(), states[0].pose.heading
        s_true = dpsi_true = 0.0
        max_tilt = states[0].pose.tilt
        jumps = 0
        problem = off_map = None
        odo0, wh0 = self.executive.odometry_distance, self.executive.wheel_heading
        if self.traction is not None:
            self.traction.reset_stats()
        watch = self.collision_watch if command.name in WATCHED_COMMANDS else None
        if watch is not None:
            watch.reset()
            stowed0 = self._arm_stowed()
        while True:
            out = step(r)
            phys.apply(out)
            if out.status is not fsw.Status.RUNNING:
                break
            t = float(d.time)
            t_next = max(min(t + T, out.next_update), t + dt)
            if out.hold and out.next_update > t + T + 1e-9 and phys.at_rest(p.rest_speed, p.rest_spin):
                d.time = out.next_update  # a pause at rest: jump to its end
                jumps += 1
            else:
                self._advance(t_next - t)
            problem = self._check()
            if problem:
                break
            if self.progress is not None:
                self.progress(command, float(d.time) - t0)
            r = phys.readings(self._visual_fix() if out.vo_request else None)
            s = phys.state(d.time - t0, command.index)
            if watch is not None:
                watch.sample(d, float(s.t))
            if not self._on_map(s):
                off_map = s  # a wheel past the edge: the terrain is unknown beyond, stop here
                states.append(s)
                break
            states.append(s)
            in_contact.append(s.in_contact)
            c = phys.turn_center_site()
            x_axis = phys.forward_axis()  # the mean attitude's x axis: the first column of 0.5 (R + R_prev)
            s_true += float((c - c_prev) @ (0.5 * (x_axis + x_prev)))
            dpsi_true += float(frames.wrap_angle(s.pose.heading - h_prev))
            c_prev, x_prev, h_prev = c, x_axis, s.pose.heading
            max_tilt = max(max_tilt, s.pose.tilt)
        exe = self.executive
        duration = float(states[-1].t)
        odo = exe.odometry_distance - odo0
        wheel_heading = exe.wheel_heading - wh0
        slip = 1.0 - s_true / odo if abs(odo) >= p.slip_min_distance else 0.0
        hslip = 1.0 - dpsi_true / wheel_heading if abs(wheel_heading) >= p.slip_min_turn else 0.0
        wall = time.perf_counter() - wall0
        frac = np.mean(np.array(in_contact, float), axis=0)
        end = states[-1]
        alerts = []
        if problem:
            self.unstable = problem
            status, reason = "unstable", "unstable"
            alerts.append(A.error(Code.SIM_UNSTABLE, command, f"deep-sim became unstable {duration:.1f} s into "
                                  f"{command.name}: {problem}; the results up to then are kept", duration))
        elif off_map is not None:
            status, reason = "stopped", "off_map"
            (x0, x1), (y0, y1) = self.terrain.bounds
            alerts.append(A.error(Code.OFF_MAP, command, f"{command.name} takes a wheel off the terrain map at "
                                  f"x={off_map.pose.position[0]:.2f} m, y={off_map.pose.position[1]:.2f} m (map: x "
                                  f"{x0:.1f}..{x1:.1f}, y {y0:.1f}..{y1:.1f}); deep-sim stops it there", duration))
        else:
            status, reason = out.status.value, (out.reason.value if out.reason else None)
            alerts += self._stop_alerts(command, out.reason, duration, odo)
            alerts += self._stall_alert(command, s_true, odo, duration, alerts)
        if watch is not None:
            alerts += self._collision_alerts(command, watch, stowed0)
        est = exe.estimate
        details = {
            "reason": reason, "odometry_distance_m": round(odo, 4), "actual_distance_m": round(s_true, 4),
            "heading_slip": round(hslip, 4), "estimate": {"x": est.planar[0], "y": est.planar[1],
                                                          "heading_deg": math.degrees(est.planar[2])},
            "estimate_error_m": float(np.linalg.norm(est.position[:2] - end.pose.position[:2])),
            "vo_updates": exe.vo_updates, "vo_slips": [round(v, 4) for v in exe.vo_slips],
            "max_tilt_deg": math.degrees(max_tilt),
            "steps": self.steps - steps0, "wall_s": round(wall, 3),
            "real_time_factor": round(duration / wall, 1) if wall > 0 and jumps == 0 else None,
        }
        if problem:
            details["problem"] = problem
        if self.traction is not None:
            details["soil"] = self.soil.name
            details["sinkage_m"] = round(self.traction.mean_sinkage(), 5)
        if command.name == "GOTO_WAYPOINT" and not problem:
            alerts += self._waypoint_truth(command, end.pose, est, out.reason)
        return DeepOutcome(command.index, command.name, status, reason, end.pose, duration, float(slip),
                           float(hslip), float(odo), float(s_true), est.planar,
                           tuple(bool(c) for c in end.in_contact), tuple(float(f) for f in frac),
                           tuple(states), tuple(alerts), bool(problem), details)

    # -- alerts --

    def _stop_alerts(self, command, reason, t: float, odo: float) -> list:
        R = fsw.Reason
        if reason is None or reason in (R.DISTANCE_REACHED, R.HEADING_REACHED, R.WAYPOINT_REACHED,
                                        R.DURATION_ELAPSED):
            return []
        name = command.name
        what = f"the executive stopped {name} after {t:.1f} s ({odo:.2f} m by odometry)"
        if reason is R.TIMEOUT:
            out = [A.error(Code.WINDOW_EXCEEDED, command, f"{what}: its timeout of {command.timeout:g} s ran out "
                           "before it finished", t)]
        elif reason is R.EXECUTIVE_LIMIT:
            out = [A.error(Code.HAZARD, command, f"{what}: it ran {self.params.executive.limit_factor:g}x its "
                           "nominal duration without finishing (stuck, blocked or slipping)", t)]
        elif reason is R.TILT_LIMIT:
            p = self.physics.pose()
            out = [A.error(Code.TILT_LIMIT, command, f"{what}: tilt {math.degrees(p.tilt):.1f} deg passed the "
                           f"onboard limit of {math.degrees(self.params.executive.tilt_limit):.0f} deg", t)]
        elif reason is R.SUSPENSION_LIMIT:
            out = [A.error(Code.SUSPENSION_LIMIT, command, f"{what}: a rocker or bogie reached its bumper stop", t)]
        elif reason is R.SLIP_LIMIT:
            exe = self.executive
            out = [A.error(Code.SLIP_LIMIT, command, f"{what}: the onboard slip check measured "
                           f"{exe.vo_slips[-1] * 100:.1f} % slip, past its limit of {exe.slip_limit * 100:.0f} %", t)]
        elif reason is R.NO_PATH:
            out = [A.error(Code.NO_PATH, command, f"{what}: autonav found no traversable arc toward "
                           f"({command.args['x']:g}, {command.args['y']:g}); every candidate crosses a hazard "
                           "cell of the onboard map", t)]
        elif reason is R.STEERING_FAULT:
            out = [A.error(Code.HAZARD, command, f"{what}: the steering did not reach its targets", t)]
        else:  # STEP_LIMIT
            out = []
        if name == "GOTO_WAYPOINT":
            out.append(A.error(Code.WAYPOINT_NOT_REACHED, command, f"waypoint ({command.args['x']:g}, "
                               f"{command.args['y']:g}) not reached in deep-sim: {reason.value}", t))
        return out

    def _collision_alerts(self, command, watch: CollisionWatch, stowed: bool) -> list:
        """COLLISION: rover parts other than the wheels touched the terrain (the first one
        named with where and when, the deepest contact and largest force seen, the others
        listed); ``stowed``: the arm was stowed when the command began."""
        touches = watch.first()
        if not touches:
            return []
        p = touches[0]
        what = f"the {'stowed ' if stowed else ''}arm's {p.part}" if p.arm else f"rover {p.part}"
        deepest, strongest = max(t.depth for t in touches), max(t.force for t in touches)
        also = f"; also {', '.join(t.part for t in touches[1:])}" if len(touches) > 1 else ""
        return [A.error(Code.COLLISION, command, f"deep-sim: {what} hits the terrain at x={p.point[0]:.2f} m, "
                        f"y={p.point[1]:.2f} m, {p.t:.1f} s into {command.name} (contact up to {deepest * 1000:.1f} mm "
                        f"deep, up to {strongest:.0f} N{also})", p.t)]

    def _arm_stowed(self) -> bool:
        """Whether the IDD servos hold the stow (their set-points, not the sagging angles)."""
        ids = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_ACTUATOR, j) for j in C.IDD_JOINTS]
        return bool(np.allclose(self.data.ctrl[ids], arm.STOW, atol=1e-6))

    def _stall_alert(self, command, s_true: float, odo: float, t: float, alerts) -> list:
        """STALLED: a DRIVE or ARC whose true progress (``s_true``, along the commanded
        direction) falls short of the distance its wheel odometry counted (``odo``) by more
        than ``max(stall_fraction * |odo|, stall_floor)``: the executive ends a drive on
        odometry and would report it done. Not when the executive already stopped it with
        an error (a timeout, a hazard) that says so."""
        key = {"DRIVE": "distance", "ARC": "length"}.get(command.name)
        if key is None or any(a.severity is A.Severity.ERROR for a in alerts):
            return []
        goal = float(command.args[key])
        sign = math.copysign(1.0, goal)
        progress, counted = sign * s_true, sign * odo
        th = self.thresholds
        shortfall = counted - progress
        if shortfall <= max(th.stall_fraction * abs(counted), th.stall_floor):
            return []
        return [A.error(Code.STALLED, command, f"{command.name} of {goal:g} m made {progress:.2f} m of true "
                        f"progress against {counted:.2f} m by wheel odometry (slip "
                        f"{shortfall / max(abs(counted), 1e-9):.0%}): short by {shortfall:.2f} m, more than "
                        f"{th.stall_fraction:.0%} of the odometry; the rover is blocked or slipping, not done", t)]

    def _waypoint_truth(self, command, pose: Pose, est, reason) -> list:
        """The rover believes it arrived; is it there?"""
        if reason is not fsw.Reason.WAYPOINT_REACHED:
            return []
        a = command.args
        miss = float(math.hypot(pose.position[0] - a["x"], pose.position[1] - a["y"]))
        if miss <= a["tolerance"]:
            return []
        vo = "with" if self.executive.visodom else "without"
        return [A.warning(Code.WAYPOINT_NOT_REACHED, command, f"the rover believes it reached ({a['x']:g}, "
                          f"{a['y']:g}) but is {miss:.2f} m from it (tolerance {a['tolerance']:g} m): "
                          f"odometry {vo} visual odometry drifted")]


def _planar(start) -> tuple[float, float, float]:
    if hasattr(start, "planar"):
        return start.planar
    if hasattr(start, "heading") and hasattr(start, "x"):
        return float(start.x), float(start.y), float(start.heading)
    try:
        x, y, h = (float(v) for v in start)
    except (TypeError, ValueError):
        raise ArgumentError(f"start must be (x, y, heading), a StartPose or a Pose, got {start!r}") from None
    return x, y, h


def _stow() -> np.ndarray:
    """The arm's stowed joint angles (:data:`rehearsal.kinematics.arm.STOW`)."""
    return np.asarray(arm.STOW, float)
