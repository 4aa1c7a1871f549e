"""The MER rover in a MuJoCo model/data pair, as the flight software and deep-sim see it:
named sensor getters (IMU, steering, wheel, rocker and bogie encoders), servo commands,
the true pose, contact counts, the parking brake and the health checks.

Parked (:meth:`RoverPhysics.set_parked`). A parked MER does not move: its wheels are
held (the executive's position hold, with its integral carrying the load), and on rigid
ground with mu 0.8 a 15 deg slope (tan 0.27) is far inside the friction cone. MuJoCo's
soft friction, though, creeps under a steady load (item 3 below), and that creep,
integrated over minutes of arm and antenna work, moved the parked rover downhill. While
the executive holds the wheels with the steering still (``ActuatorCommands.hold``
outside its ``steer`` phase: waits, visual-odometry stops, arm and head commands, the
reset's settling) deep-sim solves the friction with ``park_noslip_iterations`` MuJoCo
noslip iterations, and drops them again when the rover drives or steers. Measured (15
deg plane, aspect 90, START heading -45, IDD_UNSTOW / IDD_JOINTS / IDD_STOW /
HGA_POINT, 272 s; distance from the start pose at each command's end): with the P wheel
hold and no brake 10, 12, 23, 32 mm downhill; with the executive's PI hold alone 26 mm
(the wheels stay, the contacts creep: 10-12 mm in 120 s simply parked, arm or not); with
the brake alone 2.7 mm (the P hold's standing error, released when the hold re-bases);
with both 0.02 mm (0.1 mm at 25 deg). Braking the drive joints with damping does not do
it: 1e4 N m s/rad leaves the sideways creep (10 mm in 120 s at heading -45), 1e5 goes
unstable at 7.8 ms, and 1e4 with noslip moved the rover 8 mm uphill in 120 s (heading
90). Drives are unchanged (the quick-vs-deep cases end within 0.05 mm and 0.01 deg of
where they do unbraked); the noslip costs up to ~15 % of the steps/s while parked. (A
WAIT at rest jumps the clock, so a long WAIT never showed the creep.)
"""
from __future__ import annotations

import math

import mujoco
import numba
import numpy as np

from fsw_stubs import mobility as fsw
from rehearsal.errors import ArgumentError, SimulationError
from rehearsal.model import constants as C
from rehearsal.model import frames
from rehearsal.model.rover import RoverGeometry, load_rover
from rehearsal.state import Pose, RoverState

_FLIP = np.array([1.0, -1.0, -1.0])  # MuJoCo <-> site axes (rehearsal.model.frames)
_HALF_FLIP = 0.5 * _FLIP


@numba.njit(cache=True)
def _count_wheel_contacts(geom, ncon, is_ground, wheel_of_geom, out):
    for k in range(ncon):
        g0, g1 = geom[k, 0], geom[k, 1]
        if is_ground[g0]:
            w = wheel_of_geom[g1]
        elif is_ground[g1]:
            w = wheel_of_geom[g0]
        else:
            continue
        if w >= 0:
            out[w] += 1


def _gather(*groups) -> tuple[np.ndarray, tuple]:
    """The index arrays ``groups`` end to end, and each one's slice of the result."""
    ends = np.cumsum([len(g) for g in groups]).tolist()
    return np.concatenate(groups), tuple(slice(a, b) for a, b in zip((0, *ends[:-1]), ends))


class RoverPhysics:
    """Named access to the MER rover in a MuJoCo model/data pair (dm_control-style
    getters): sensors as the flight software reads them, servo commands, the true pose."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, geometry: RoverGeometry | None = None, *,
                 park_noslip_iterations: int = 0):
        self.model, self.data = model, data
        self.geometry = geometry or load_rover(C.DEFAULT_ROVER)
        #: noslip iterations while parked (DeepSimParams.park_noslip_iterations)
        self.park_noslip_iterations = int(park_noslip_iterations)
        self.parked = False
        self._free_noslip = int(model.opt.noslip_iterations)
        #: the soil's traction (rehearsal.deep.traction.SoilTraction) or None on rigid soil:
        #: the parking brake hands the wheels back to Coulomb friction while parked
        self.traction = None
        #: the wheels' local ground (rehearsal.deep.local_ground.LocalGround) or None when
        #: they touch the height field itself: set with :meth:`set_ground`
        self.ground = None
        #: the parts' terrain gate (rehearsal.deep.part_gate.TerrainGate) or None: every
        #: pair switched on when a state is set from outside (:meth:`place`)
        self.gate = None

        def oid(kind, name):
            i = mujoco.mj_name2id(model, kind, name)
            if i < 0:
                raise SimulationError(f"the model has no {kind.name[6:].lower()} {name!r}")
            return i

        J, A, S, G = (mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_ACTUATOR, mujoco.mjtObj.mjOBJ_SITE,
                      mujoco.mjtObj.mjOBJ_GEOM)

        def qadr(names):
            return np.array([model.jnt_qposadr[oid(J, n)] for n in names])

        self.body = oid(mujoco.mjtObj.mjOBJ_BODY, C.ROVER_BODY)
        self.frame_site = oid(S, C.ROVER_FRAME_SITE)
        self.wheel_sites = np.array([oid(S, n) for n in C.WHEEL_SITES])
        self.middle_sites = self.wheel_sites[[C.WHEELS.index("lm"), C.WHEELS.index("rm")]]
        self.wheel_geoms = np.array([oid(G, n) for n in C.WHEEL_GEOMS])
        self.wheel_of_geom = np.full(model.ngeom, -1, np.int64)
        self.wheel_of_geom[self.wheel_geoms] = np.arange(len(self.wheel_geoms))
        self.terrain_geom = oid(G, C.TERRAIN_GEOM)
        #: geoms the wheels stand on: the terrain, and the local ground's planes
        self.is_ground = np.zeros(model.ngeom, bool)
        self.is_ground[self.terrain_geom] = True
        root = oid(J, C.ROOT_JOINT)
        self.root_q, self.root_v = int(model.jnt_qposadr[root]), int(model.jnt_dofadr[root])
        self.q_rocker, self.q_bogie = qadr(C.ROCKER_JOINTS), qadr(C.BOGIE_JOINTS)
        self.q_steer, self.q_drive = qadr(C.STEER_JOINTS), qadr(C.DRIVE_JOINTS)
        self.q_idd, self.q_pma, self.q_hga = qadr(C.IDD_JOINTS), qadr(C.PMA_JOINTS), qadr(C.HGA_JOINTS)
        # actuators carry their joint's name (mer.xml)
        self.a_steer = np.array([oid(A, n) for n in C.STEER_JOINTS])
        self.a_drive = np.array([oid(A, n) for n in C.DRIVE_JOINTS])
        self.a_heads = np.array([oid(A, n) for n in (*C.IDD_JOINTS, *C.PMA_JOINTS, *C.HGA_JOINTS)])
        self.q_heads = np.r_[self.q_idd, self.q_pma, self.q_hga]
        # one gather of qpos for what a sample or a reading holds, split into views of the copy
        self._q_state, self._state_slices = _gather(self.q_steer, self.q_idd, self.q_pma, self.q_hga)
        self._q_read, self._read_slices = _gather(self.q_steer, self.q_drive, self.q_rocker, self.q_bogie)
        self.v_drive = np.array([model.jnt_dofadr[oid(J, n)] for n in C.DRIVE_JOINTS])
        sid = oid(mujoco.mjtObj.mjOBJ_SENSOR, C.IMU_QUAT_SENSOR)
        self.s_quat = int(model.sensor_adr[sid])
        self._quat_slice = slice(self.s_quat, self.s_quat + 4)
        sid = oid(mujoco.mjtObj.mjOBJ_SENSOR, C.IMU_GYRO_SENSOR)
        self.s_gyro = int(model.sensor_adr[sid])
        self._actuator_ids: dict[str, int] = {}
        # views into MjData (its arrays keep their memory): the health check runs every update
        self._warning_number, self._qpos, self._qvel = data.warning.number, data.qpos, data.qvel
        self._sensordata = data.sensordata
        self._xmat, self._site_xpos = data.xmat, data.site_xpos
        self.minimum_z = float(model.geom_pos[self.terrain_geom][2]) - float(
            model.hfield_size[model.geom_dataid[self.terrain_geom]][3])
        self.warning_counts = self._warnings()

    # -- getters --

    # (indexing qpos with an index array copies it: the getters hand out their own arrays)

    def rocker_angles(self) -> np.ndarray:
        return self._qpos[self.q_rocker]

    def bogie_angles(self) -> np.ndarray:
        return self._qpos[self.q_bogie]

    def steer_angles(self) -> np.ndarray:
        return self._qpos[self.q_steer]

    def wheel_angles(self) -> np.ndarray:
        return self._qpos[self.q_drive]

    def imu_quat(self) -> np.ndarray:
        return self._sensordata[self.s_quat:self.s_quat + 4].copy()

    def imu_gyro(self) -> np.ndarray:
        return self._sensordata[self.s_gyro:self.s_gyro + 3].copy()

    def readings(self, visual_pose: fsw.VisualPose | None = None) -> fsw.SensorReadings:
        """What the flight software reads (call after the forward pass: ``mj_step1``)."""
        q = self._qpos[self._q_read]  # a copy: the readings own it
        steer, wheel, rocker, bogie = self._read_slices
        return fsw.SensorReadings(float(self.data.time), q[steer], q[wheel], self._sensordata[self._quat_slice].copy(),
                                  q[rocker], q[bogie], visual_pose)

    def pose(self) -> Pose:
        """The true pose: the ``rover_frame`` site (at the body origin) with the body's axes
        (:func:`rehearsal.model.frames.site_pose_from_mj`, written out on the five matrix
        entries it reads: the executive's loop asks for it every update)."""
        m = self._xmat[self.body].tolist()
        # R_site = FLIP R_mj FLIP: the entries (2,0) and (1,0) change sign, (0,0), (2,1), (2,2) do not
        pitch = math.asin(min(1.0, max(-1.0, m[6])))
        heading = math.atan2(-m[3], m[0])
        roll = math.atan2(m[7], m[8])
        q = self._qpos
        rk, bg = self.q_rocker, self.q_bogie
        return Pose(self._site_xpos[self.frame_site] * _FLIP, heading, pitch, roll,
                    (float(q[rk[0]]), float(q[rk[1]])), (float(q[bg[0]]), float(q[bg[1]])))

    def attitude(self) -> np.ndarray:
        """True R_site_rover."""
        return frames.rot_site_from_mj(self.data.xmat[self.body].reshape(3, 3))

    def forward_axis(self) -> np.ndarray:
        """The rover's x axis in the site frame: the first column of :meth:`attitude`
        (FLIP R_mj FLIP: the body x axis with its y and z negated), without the products."""
        m = self._xmat[self.body]
        return np.array([m[0], -m[3], -m[6]])

    def turn_center_site(self) -> np.ndarray:
        """True site-frame position of the turn centre C at axle height: midway between
        the middle wheels' centres (the point the wheel odometry measures)."""
        x = self._site_xpos
        return (x[self.middle_sites[0]] + x[self.middle_sites[1]]) * _HALF_FLIP

    def wheel_centers(self) -> np.ndarray:
        return self._site_xpos[self.wheel_sites] * _FLIP  # frames.mj_to_site

    def set_ground(self, ground) -> None:
        """Stand the wheels on a :class:`~rehearsal.deep.local_ground.LocalGround` (its
        planes count as terrain for :meth:`contact_counts`)."""
        self.ground = ground
        self.is_ground[np.asarray(ground.plane_geoms).ravel()] = True

    def contact_counts(self) -> np.ndarray:
        """(6,) contacts between each wheel and the terrain (or its local ground)."""
        d = self.data
        out = np.zeros(6, np.int64)
        if d.ncon:
            _count_wheel_contacts(d.contact.geom, d.ncon, self.is_ground, self.wheel_of_geom, out)
        return out

    def wheel_contacts(self) -> np.ndarray:
        return self.contact_counts() > 0

    def state(self, t: float, command_index: int) -> RoverState:
        q = self._qpos[self._q_state]  # indexing with an index array copies: the state owns its arrays
        steer, idd, pma, hga = self._state_slices
        return RoverState(float(t), self.pose(), int(command_index), q[steer], q[idd], q[pma], q[hga],
                          self.wheel_centers(), self.wheel_contacts())

    # -- commands --

    def apply(self, commands: fsw.ActuatorCommands) -> None:
        """Servo commands; the parking brake is set while the wheels are held and the
        steering is not being moved (``hold``, any phase but the executive's ``steer``)."""
        self.data.ctrl[self.a_steer] = commands.steer
        self.data.ctrl[self.a_drive] = commands.wheel_rates
        for name, value in commands.ctrl.items():
            self.data.ctrl[self.actuator_id(name)] = value
        self.set_parked(bool(commands.hold) and commands.phase != "steer")

    def set_parked(self, parked: bool) -> None:
        """Set or release the parking brake: ``park_noslip_iterations`` MuJoCo noslip
        iterations (at least; the model's own setting is restored on release). A change
        redoes the forward pass (``mj_step1``): MuJoCo lays out the constraint data it
        hands the next ``mj_step2`` for the noslip setting it was made with."""
        if parked == self.parked:
            return
        opt = self.model.opt
        before = int(opt.noslip_iterations)
        if parked:
            self._free_noslip = before
            opt.noslip_iterations = max(before, self.park_noslip_iterations)
        else:
            opt.noslip_iterations = self._free_noslip
        self.parked = parked
        if self.traction is not None:
            # the contacts change dimension (frictionless <-> Coulomb): redo the forward
            # pass in full so the soil has this state's wheel loads
            if not parked:
                self.traction.take_over()
            self.traction.engage(not parked)
            mujoco.mj_forward(self.model, self.data)
            self.traction.measure_loads()
        elif int(opt.noslip_iterations) != before:
            mujoco.mj_step1(self.model, self.data)

    def actuator_id(self, name: str) -> int:
        i = self._actuator_ids.get(name)
        if i is None:
            i = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_ACTUATOR, name)
            if i < 0:
                raise ArgumentError(f"the model has no actuator {name!r}")
            self._actuator_ids[name] = i
        return i

    def hold_heads(self) -> None:
        """Arm, mast and antenna servos hold their joints where they are."""
        self.data.ctrl[self.a_heads] = self.data.qpos[self.q_heads]

    def place(self, settled, *, lift: float = 0.0, steer=None, idd=None) -> None:
        """Put the rover at rest in a settled configuration (a :class:`SettleResult` or
        anything with position, heading, pitch, roll, rocker, bogie), ``lift`` m higher."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        pos, quat = frames.mj_pose_from_site(np.asarray(settled.position, float), settled.heading, settled.pitch,
                                             settled.roll)
        d.qpos[self.root_q:self.root_q + 3] = pos + np.array([0.0, 0.0, lift])
        d.qpos[self.root_q + 3:self.root_q + 7] = quat
        d.qpos[self.q_rocker] = np.asarray(settled.rocker, float)
        d.qpos[self.q_bogie] = np.asarray(settled.bogie, float)
        steer = getattr(settled, "steer", None) if steer is None else steer
        d.qpos[self.q_steer] = np.zeros(4) if steer is None else np.asarray(steer, float)
        if idd is not None:
            d.qpos[self.q_idd] = np.asarray(idd, float)
        d.qvel[:] = 0.0
        d.ctrl[:] = 0.0
        d.ctrl[self.a_steer] = d.qpos[self.q_steer]
        self.hold_heads()
        if self.gate is not None:
            self.gate.all_on()
        if self.ground is not None:
            self.ground.refresh()
        mujoco.mj_forward(m, d)
        self.warning_counts = self._warnings()

    # -- health --

    def _warnings(self) -> np.ndarray:
        return self._warning_number.copy()

    def problem(self) -> str | None:
        """Why the state cannot be trusted (None if it can): a MuJoCo warning since the
        last check (MuJoCo resets the data on a bad qpos/qvel/qacc), or a non-finite state."""
        d = self.data
        if self._warning_number.tolist() == self.warning_counts.tolist():  # the usual case: no change
            new = ()
        else:
            counts = self._warnings()
            new = np.flatnonzero(counts > self.warning_counts)
            self.warning_counts = counts
        if len(new):
            names = ", ".join(mujoco.mjtWarning(int(i)).name for i in new)
            return f"MuJoCo warning {names} (t = {d.time:.3f} s)"
        # a sum is finite only if every term is (or for terms near 1e308: broken anyway);
        # over Python floats: a third of numpy's sum of these few elements
        if not math.isfinite(sum(self._qpos.tolist()) + sum(self._qvel.tolist())):
            return f"non-finite state at t = {d.time:.3f} s"
        return None

    def speed(self) -> tuple[float, float]:
        vx, vy, vz, wx, wy, wz = self._qvel[self.root_v:self.root_v + 6].tolist()
        return math.sqrt(vx * vx + vy * vy + vz * vz), math.sqrt(wx * wx + wy * wy + wz * wz)

    def at_rest(self, speed: float, spin: float) -> bool:
        """Body slower than ``speed`` (m/s), body and wheels turning slower than ``spin`` (rad/s)."""
        v, w = self.speed()
        return v < speed and w < spin and float(np.max(np.abs(self.data.qvel[self.v_drive]))) < spin
