"""Deep-sim arm commands: the IDD flight-software controller (``fsw_stubs.idd``)
in closed loop with the MuJoCo arm (seed 2.4: the simulated sensors feed the
on-board software, whose commands drive the simulated actuators).

Sensors, read from the simulation each control period (``ArmParams.control_dt``):
joint encoders = the arm's ``qpos``; the instruments' contact switch = a
contact between any geom of the turret body (the four instruments and the
turret) and anything not on the arm, with a normal force above
:data:`CONTACT_FORCE`. Actuators: the five arm position servos of ``mer.xml``
get the controller's set-points.

Servo model. The MJCF servos are stiff for tracking (kp 80 N m/rad) but not for
load: held against Mars gravity with kp alone, the shoulder sags 3.1 deg at the
ready pose (18 mm at the tool) and 7.5 deg at full reach (13 cm). MER's flight
software compensates gravity droop (Baumgartner et al. 2005: "deflection
compensation due to gravity and tilt-induced droop"), and a real joint servo's
integral term removes the static error. :class:`ArmServos` models that with a
gravity feed-forward on the arm joints, ``qfrc_applied[arm] = qfrc_bias[arm]``
(bias of the last physics step: gravity plus the velocity-product terms,
which are negligible at 1 deg/s), refreshed every physics step. Without it a
< 1 mm placement would need kp of about 1.1e4 N m/rad (extrapolated: kp 8000
measured 1.4 mm at full reach).

In :class:`rehearsal.deep.engine.DeepSim` the feed-forward is refreshed at every
controller update (1/8 s; ``DeepSim.simulate`` owns the physics stepping) from
the bias of the forward pass just made (``mj_step1``), and ``qfrc_applied``
keeps it between updates and after the command (MuJoCo never clears it): exact
while the arm is at rest, which is when placements are measured.

Wiring. :func:`install` puts an :class:`ArmCommandHandler` into
``DeepSim.handlers`` for IDD_UNSTOW, IDD_STOW, IDD_JOINTS and IDD_PLACE (the
hook ``handler(command) -> DeepOutcome``); it runs the controller through
``DeepSim.simulate`` with ``ActuatorCommands.ctrl`` naming the arm actuators,
and adds the arm's own results and alerts to the outcome. The feed-forward
should also act between arm commands and while ``reset()`` settles the rover
(it zeroes ``qfrc_applied``; the arm then sags ~3 deg before the first arm
command): :func:`install` registers :meth:`ArmServos.hold` in
``DeepSim.update_hooks`` when the simulator has that list (callables run on
the data before every physics advance).
:func:`run_arm_command` runs a command on a bare model/data pair (no DeepSim).
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import mujoco
import numpy as np

from fsw_stubs import mobility as fsw_mobility
from fsw_stubs.idd import IddController, IddOutput, IddSensors, Reason, Status
from rehearsal import alerts as A
from rehearsal.alerts import Code
from rehearsal.errors import ArgumentError, SimulationError
from rehearsal.kinematics import idd
from rehearsal.kinematics.arm import ArmParams
from rehearsal.model import constants as C
from rehearsal.model.mjcf import name_id as _id
from rehearsal.model.mjcf import subtree_bodies

#: Contact-switch threshold (N, normal force), ESTIMATE: the MER instruments'
#: contact sensors close at first touch; a small force keeps a grazing contact
#: of one physics step from counting.
CONTACT_FORCE = 0.1
#: Longest a command may run in deep-sim beyond its planned duration (s) before
#: it is cut off (a controller that never ends is a bug, not a result).
OVERRUN = 120.0

ARM_COMMANDS = ("IDD_UNSTOW", "IDD_STOW", "IDD_JOINTS", "IDD_PLACE")



class ArmServos:
    """The IDD's sensors and servos on a deep-sim model (``build_model``)."""

    def __init__(self, model: mujoco.MjModel, *, gravity_compensation: bool = True,
                 contact_force: float = CONTACT_FORCE):
        self.m = model
        obj = mujoco.mjtObj
        joints = [_id(model, obj.mjOBJ_JOINT, j) for j in C.IDD_JOINTS]
        self.qadr = np.array([model.jnt_qposadr[j] for j in joints])
        self.vadr = np.array([model.jnt_dofadr[j] for j in joints])
        self.actuators = np.array([_id(model, obj.mjOBJ_ACTUATOR, j) for j in C.IDD_JOINTS])
        self.ctrlrange = model.actuator_ctrlrange[self.actuators].copy()
        self.gravity_compensation = bool(gravity_compensation)
        self.contact_force = float(contact_force)
        arm_root = _id(model, obj.mjOBJ_BODY, C.IDD_BASE_BODY)
        turret = _id(model, obj.mjOBJ_BODY, C.IDD_LINK_BODIES[-1])
        arm_bodies = set(subtree_bodies(model, arm_root))
        self.arm_geoms = frozenset(g for g in range(model.ngeom) if model.geom_bodyid[g] in arm_bodies)
        self.turret_geoms = frozenset(g for g in self.arm_geoms if model.geom_bodyid[g] == turret)
        self.frame_site = _id(model, obj.mjOBJ_SITE, C.ROVER_FRAME_SITE)
        self.tool_sites = {t: _id(model, obj.mjOBJ_SITE, s) for t, s in C.TOOL_SITES.items()}
        self._force = np.zeros(6)

    def q(self, data: mujoco.MjData) -> np.ndarray:
        """Joint encoders (rad)."""
        return data.qpos[self.qadr].copy()

    def contact(self, data: mujoco.MjData) -> bool:
        """The contact switch: a turret geom touching a non-arm geom with a normal
        force above ``contact_force``."""
        turret, arm = self.turret_geoms, self.arm_geoms
        # the geom pairs as one list (every update: a contact's struct view costs more than the test)
        for i, (g1, g2) in enumerate(data.contact.geom.tolist()):
            if (g1 in turret and g2 not in arm) or (g2 in turret and g1 not in arm):
                mujoco.mj_contactForce(self.m, data, i, self._force)
                if self._force[0] > self.contact_force:
                    return True
        return False

    def sensors(self, data: mujoco.MjData) -> IddSensors:
        return IddSensors(float(data.time), self.q(data), self.contact(data))

    def clipped(self, q_target) -> np.ndarray:
        """Set-points clipped to the actuators' control range (``np.clip``, without its
        dispatch: every update)."""
        return np.minimum(np.maximum(q_target, self.ctrlrange[:, 0]), self.ctrlrange[:, 1])

    def command(self, data: mujoco.MjData, q_target) -> None:
        """Servo set-points (clipped to the actuators' control range)."""
        data.ctrl[self.actuators] = self.clipped(q_target)

    def hold(self, data: mujoco.MjData) -> None:
        """Before each physics step: the gravity feed-forward (module docstring)."""
        if self.gravity_compensation:
            data.qfrc_applied[self.vadr] = data.qfrc_bias[self.vadr]

    def step(self, data: mujoco.MjData, nstep: int) -> None:
        """``nstep`` physics steps, the feed-forward refreshed before each."""
        for _ in range(nstep):
            self.hold(data)
            mujoco.mj_step(self.m, data)

    def tool_point(self, data: mujoco.MjData, tool: str) -> np.ndarray:
        """Tool point in the rover frame from the simulation (kinematics refreshed)."""
        mujoco.mj_kinematics(self.m, data)
        R = data.site_xmat[self.frame_site].reshape(3, 3)
        site = self.tool_sites[idd.tool_spec(tool).name]
        return R.T @ (data.site_xpos[site] - data.site_xpos[self.frame_site])


@dataclass(frozen=True)
class ArmCommandResult:
    """A deep-sim arm command: end status and reason, duration (s), final
    encoders ``q`` (rad), whether the contact switch ended it, samples of
    (t, q) every control period, and for IDD_PLACE the planned placement point
    and the simulated tool point at the end (rover frame, m)."""

    name: str
    status: Status
    reason: str | None
    message: str
    duration: float
    q: np.ndarray
    contact: bool
    t: np.ndarray
    q_samples: np.ndarray
    target: np.ndarray | None = None
    tool_point: np.ndarray | None = None
    extra: dict = field(default_factory=dict)

    @property
    def placement_error(self) -> float | None:
        """Distance (m) of the simulated tool point from the IK target."""
        if self.target is None or self.tool_point is None:
            return None
        return float(np.linalg.norm(self.tool_point - self.target))


def run_arm_command(model: mujoco.MjModel, data: mujoco.MjData, command, *, controller: IddController | None = None,
                    servos: ArmServos | None = None, params: ArmParams | None = None,
                    rover: str = C.DEFAULT_ROVER, pose_estimate=None, step=None,
                    max_duration: float | None = None) -> ArmCommandResult:
    """Run one arm command (a parsed ``Command`` named in :data:`ARM_COMMANDS`) in
    closed loop until the controller ends it.

    Every control period: read the sensors, step the controller, send its
    set-points to the servos, advance the physics by ``control_dt`` (``step(n)``
    when given, else :meth:`ArmServos.step`). ``pose_estimate`` (position,
    heading, pitch, roll in the site frame: the flight software's estimate)
    converts a site-frame IDD_PLACE. ``max_duration`` (s) cuts a run off
    (default: the planned duration of the command plus :data:`OVERRUN`).
    Raises :class:`SimulationError` if the state goes non-finite."""
    if command.name not in ARM_COMMANDS:
        raise ArgumentError(f"not an arm command: {command.name}")
    servos = servos or ArmServos(model)
    controller = controller or IddController(params or ArmParams(), rover)
    dt = controller.params.control_dt
    nsub = max(1, int(round(dt / model.opt.timestep)))
    advance = step or (lambda n: servos.step(data, n))
    t_start = float(data.time)
    out: IddOutput = controller.start(command, servos.sensors(data), pose_estimate=pose_estimate)
    limit = max_duration if max_duration is not None else controller.planned_duration + OVERRUN
    ts, qs = [t_start], [servos.q(data)]
    while out.status == Status.RUNNING:
        servos.command(data, out.q_target)
        advance(nsub)
        if not (np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))):
            raise SimulationError(f"deep-sim went non-finite during {command.name} at t = {data.time:.3f} s")
        ts.append(float(data.time))
        qs.append(servos.q(data))
        if data.time - t_start > limit:
            out = IddOutput(servos.q(data), Status.STOPPED, Reason.TIMEOUT,
                            f"{command.name} still running {limit:.0f} s after it started")
            break
        out = controller.step(servos.sensors(data))
    servos.command(data, out.q_target)
    target = tool = None
    extra = {}
    plan = getattr(controller, "plan", None)
    if command.name == "IDD_PLACE" and plan is not None:
        target = plan.end.copy()
        tool = servos.tool_point(data, plan.tool)
        extra = {"branch": plan.place.branch, "q_place": plan.place.q.copy()}
    return ArmCommandResult(command.name, out.status, out.reason, out.message, float(data.time) - t_start,
                            servos.q(data), out.contact, np.array(ts), np.array(qs), target, tool, extra)


# ----------------------------------------------------------------------------- DeepSim hook

_STATUS = {Status.RUNNING: fsw_mobility.Status.RUNNING, Status.DONE: fsw_mobility.Status.DONE,
           Status.STOPPED: fsw_mobility.Status.STOPPED}


class ArmCommandHandler:
    """The arm commands of a :class:`rehearsal.deep.engine.DeepSim`: one controller and
    one set of servos for the simulator's lifetime (the controller keeps no state
    between commands; the servos keep the gravity feed-forward)."""

    def __init__(self, sim, params: ArmParams | None = None, *, gravity_compensation: bool = True):
        self.sim = sim
        self.servos = ArmServos(sim.model, gravity_compensation=gravity_compensation)
        self.controller = IddController(params or ArmParams(), sim.rover)
        self.last: IddOutput | None = None
        self.start_q = np.zeros(5)

    def __call__(self, command):
        sim, d, ctrl, servos = self.sim, self.sim.data, self.controller, self.servos
        if command.name not in ARM_COMMANDS:
            raise ArgumentError(f"not an arm command: {command.name}")
        mujoco.mj_step1(sim.model, d)
        servos.hold(d)
        estimate = sim.executive.estimate  # the flight software's pose, for site-frame targets
        sensors = servos.sensors(d)
        self.start_q = sensors.q
        first = ctrl.start(command, sensors, pose_estimate=estimate)
        t0 = float(d.time)
        limit = ctrl.planned_duration + OVERRUN
        pending = [first]
        phase = command.name.lower()

        def step(readings: fsw_mobility.SensorReadings) -> fsw_mobility.ActuatorCommands:
            out = pending.pop() if pending else ctrl.step(servos.sensors(d))
            if out.status == Status.RUNNING and readings.t - t0 > limit:
                out = IddOutput(servos.q(d), Status.STOPPED, Reason.TIMEOUT,
                                f"{command.name} still running {limit:.0f} s after it started")
            self.last = out
            servos.hold(d)
            held = sim.executive.hold(readings)  # wheels and steering held while the arm works
            return fsw_mobility.ActuatorCommands(held.steer, held.wheel_rates, _STATUS[out.status], out.reason,
                                                 phase, True, False, readings.t + ctrl.params.control_dt,
                                                 dict(zip(C.IDD_JOINTS, servos.clipped(out.q_target).tolist())))

        outcome = sim.simulate(command, step)
        return self._augment(command, outcome)

    def _augment(self, command, outcome):
        """The arm's results in ``details`` and its alerts."""
        out, ctrl = self.last, self.controller
        d = self.sim.data
        details = dict(outcome.details)
        details.update({"arm_status": out.status.value, "arm_reason": out.reason.value if out.reason else None,
                        "arm_message": out.message, "contact": bool(out.contact),
                        "idd_deg": np.degrees(self.servos.q(d)).round(4).tolist(),
                        "start_idd_deg": np.degrees(self.start_q).round(4).tolist(),
                        "planned_duration_s": round(ctrl.planned_duration, 3)})
        plan = ctrl.plan if command.name == "IDD_PLACE" else None
        if plan is not None:
            tool = self.servos.tool_point(d, plan.tool)
            details.update({"tool": plan.tool, "branch": plan.place.branch,
                            "target_rover": plan.end.round(6).tolist(), "tool_point_rover": tool.round(6).tolist(),
                            "placement_error_m": float(np.linalg.norm(tool - plan.end))})
        alerts = list(outcome.alerts) + self._alerts(command, out, outcome.duration)
        return replace(outcome, details=details, alerts=tuple(alerts))

    @staticmethod
    def _alerts(command, out: IddOutput, t: float) -> list:
        if out.status != Status.STOPPED:
            return []
        what = f"the IDD controller stopped {command.name} after {t:.1f} s: {out.message}"
        code = {Reason.CONTACT: Code.COLLISION, Reason.TRACKING: Code.COLLISION, Reason.JOINT_LIMIT: Code.JOINT_LIMIT,
                Reason.UNREACHABLE: Code.IDD_UNREACHABLE, Reason.NOT_CONVERGED: Code.HAZARD,
                Reason.TIMEOUT: Code.WINDOW_EXCEEDED}[out.reason]
        return [A.error(code, command, what, t)]


def install(sim, params: ArmParams | None = None, **kwargs) -> ArmCommandHandler:
    """Give ``sim`` (a :class:`rehearsal.deep.engine.DeepSim`) its arm commands, and,
    where the simulator offers per-update hooks (``sim.update_hooks``: callables
    ``hook(data)`` run before every physics advance, the reset's settling
    included), the arm's gravity feed-forward on every update of every command."""
    handler = ArmCommandHandler(sim, params, **kwargs)
    for name in ARM_COMMANDS:
        sim.handlers[name] = handler
    hooks = getattr(sim, "update_hooks", None)
    if hooks is not None:
        hooks.append(handler.servos.hold)
    return handler
