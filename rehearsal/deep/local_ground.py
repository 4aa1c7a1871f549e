"""Local ground: each wheel against planes fitted to the height map under it, step by step.

Why. MuJoCo collides a wheel with every height-field prism under its bounding box, so a
step's cost grows with the cells under each wheel: on the bundled terrain resampled to
2 cm cells the narrow phase is ~85 % of a step and deep-sim runs at half its 5 cm speed
(:mod:`rehearsal.deep.contact`, item 4; ``scripts/bench_deepsim.py`` section 7). The
contact a wheel feels is a point or two on its rim: this module finds them on the height
map itself and hands MuJoCo a plane through each, so the contact cost no longer depends
on the map's resolution.

How. Every ``ContactSettings.ground_update_steps`` physics steps (8: twice per 8 Hz
update), before the step's collision, for each wheel, quick-sim's rim-contact kernel
(:func:`rehearsal.kinematics.settle._rim_clearance`, the settle solver's: the deep model's
wheel geom swept, its lower rim at most half a cell apart across the tread's stations, an
ellipsoid's rounded tread or a cylinder's flat one, the lowest local minima refined and
found exactly on MuJoCo's triangulated height field) returns up to two contact candidates: the rim point ``X``, its clearance
``g`` over the map and the map's gradient there. Each candidate places one
plane (a MuJoCo ``plane`` geom on a mocap body, :data:`PLANES_PER_WHEEL` a wheel) through
the map point under ``X`` with the map's normal (the crease's on an edge). The wheel's
ellipsoid then meets the plane as it met the height field's prism there (its support
point toward the plane, the same soft contact, friction and priority: the plane geoms
carry the terrain geom's contact parameters). A missing second candidate parks its
plane :data:`PARKED_DEPTH` below the wheel and out of the collision (its conaffinity 0:
MuJoCo pairs a plane on a body welded to the world with every body, each step), as does a contact off the map (the kernel
clamps the map at its edge; the height field, like the map, ends there). The candidates come from the wheel pose of
the last forward pass, and the planes stay until the next placement: at 5 cm/s a wheel
moves 3 mm in 8 steps, the plane is tangent to the map where it touched, and rolling on
over a rim or an edge leaves the disk within ~d^2 / 2 R_w (0.04 mm) of the plane; a
second contact ahead (an edge, a rock's face) is reported once it comes within 1 cm of
the lowest rim point (the kernel's refine margin), before the wheel can reach it.
Placing every step instead changes no end of the bench's sequence against the height
field by more than 0.2 mm and 0.05 deg (section 7) and costs a fifth of the speed.

Held wheels. A wheel whose centre and axle moved less than ``ContactSettings.ground_hold``
(1 um along each axis, and 1e-6 in each component of the axle's unit vector) since its
planes were placed keeps them: the planes it would get lie within about that distance
times the map's slope of them (its rim point moves with it), a thousandth of the contact's
0.9 mm penetration. Parked (arm and head moves, the visual-odometry stops), the wheels
drift 0.1-1 um between placements and seven placements in ten keep every wheel's planes;
driving, a wheel moves 3 mm between placements and is placed every time. On the bundled
sol the placements cost 0.28 s instead of 0.45 s, and deep-sim's end poses move by up to
13 um and 0.0002 deg (the closed loop carries the differences on); an arm move on rough
ground ends within 20 um of where it ends with every wheel placed every time
(tests/deep/test_local_ground.py). ``refresh()`` (a state set from outside) places every wheel.

What still collides with the height field: everything but the wheels (body, rockers,
bogies, arm, mast): each wheel's body is excluded from the world body (MuJoCo's
``exclude``), and the planes collide with their own wheel only (a contype/conaffinity bit
per wheel, above those the model uses). Those other parts meet the field only while they
can reach it before the next placement (:mod:`rehearsal.deep.part_gate`, checked at each
placement; the same contacts).

Fidelity: the plane is the map's tangent plane at the disk's contact point; against a
height-field prism the ellipsoid found the triangle of the bilinear cell under its
support point. They differ where the map curves within the wheel's footprint (a plane
does not bend with it) and where a wheel meets three or more separate features at once
(two candidates). Measured against the height field (``scripts/bench_deepsim.py --only
cells``: the bundled example's six mobility commands, 210 s of driving): every command's
end within 3.8 mm, 0.06 deg of heading and 0.01 deg of attitude at 5 cm cells, 5.6 mm /
0.04 / 0.01 at 2 cm. Where they parted: a 12 cm step at 2 cm cells, a 2 cm-wide face on
the height field, stalled the ellipsoid (STALLED) while on the planes the wheel rolled over
the edge (the crease normal) as quick-sim's disk does; with the drives' motor inertia
(mjcf/mer/README.md) both climb it (tests/deep/test_local_ground.py). A wheel jammed
against a 50 cm wall rides up its face on Coulomb friction to the bogie's stop
(tests/test_hostile.py). The deep-sim tests hold unchanged (tests/deep).
"""
from __future__ import annotations

import math

import mujoco
import numpy as np
from numba import njit

from rehearsal.errors import ArgumentError, ModelError
from rehearsal.kinematics.settle import _rim_clearance, rim_tables
from rehearsal.model import constants as C

#: Contact planes per wheel: the rim-contact kernel's two lowest minima (a wheel against
#: a rock edge touches the edge and the ground at once).
PLANES_PER_WHEEL = 2
#: Where an unused plane waits: this far below its wheel's centre, m (far past any
#: penetration; MuJoCo makes no contact while the distance exceeds the margin, 0).
PARKED_DEPTH = 10.0


def plane_name(wheel: str, k: int) -> str:
    return f"ground_{wheel}_{k}"


def _free_bits(spec: mujoco.MjSpec, n: int) -> list[int]:
    used = 0
    for g in spec.geoms:
        used |= int(g.contype) | int(g.conaffinity)
    bits = [b for b in range(31) if not used >> b & 1]
    if len(bits) < n:
        raise ModelError(f"the MER model uses {31 - len(bits)} of 31 contact bits; the local ground needs {n} more")
    return bits[:n]


def add_local_ground(spec: mujoco.MjSpec) -> None:
    """Edit a scene's spec (before compiling): the wheels stop colliding with the height
    field and each gets :data:`PLANES_PER_WHEEL` contact planes on mocap bodies."""
    terrain = spec.geom(C.TERRAIN_GEOM)
    if terrain is None:
        raise ModelError(f"the scene has no terrain geom {C.TERRAIN_GEOM!r}")
    bits = _free_bits(spec, len(C.WHEEL_GEOMS))
    for wheel, name, bit in zip(C.WHEELS, C.WHEEL_GEOMS, bits):
        g = spec.geom(name)
        if g is None:
            raise ModelError(f"the MER model has no wheel geom {name!r}")
        g.contype = int(g.contype) | (1 << bit)
        spec.add_exclude(bodyname1=g.parent.name, bodyname2="world")
        for k in range(PLANES_PER_WHEEL):
            body = spec.worldbody.add_body(name=plane_name(wheel, k), mocap=True, pos=[0.0, 0.0, -PARKED_DEPTH])
            # size: drawing only (group 5, hidden); to the collider a plane is infinite
            body.add_geom(name=plane_name(wheel, k), type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0.15, 0.15, 0.01],
                          contype=0, conaffinity=1 << bit, group=5, rgba=[0.9, 0.5, 0.1, 0.3],
                          friction=terrain.friction, solref=terrain.solref, solimp=terrain.solimp,
                          priority=terrain.priority, condim=terrain.condim,
                          margin=terrain.margin, gap=terrain.gap)


@njit(cache=True)
def _place_planes(elev, res, ox, oy, xpos, xmat, wheels, radius, half_width, profile, rim, tread, fk, cand, mocap,
                  pos, quat, gap, planes, bits, geom_ca, body_ca, placed, hold):
    """For each wheel (geom ids ``wheels``, MuJoCo frame poses in ``xpos``/``xmat``): the
    rim-contact candidates on the map (site frame) -> planes at ``pos``/``quat`` of the
    mocap bodies ``mocap[w, k]``; ``gap[w, k]`` the candidate's clearance (inf: parked).
    A parked plane's conaffinity (geom ``planes[0, w, k]``, body ``planes[1, w, k]``) is 0,
    a placed one's ``bits[w, k]``. ``placed[w]`` is the wheel's centre and axle (MuJoCo
    frame) when its planes were placed: a wheel less than ``hold`` from it on each of the
    six keeps its planes (NaN rows, or a hold of 0: every wheel is placed)."""
    nw, nk = mocap.shape
    for w in range(nw):
        gid = wheels[w]
        pw = placed[w]
        if (abs(xpos[gid, 0] - pw[0]) < hold and abs(xpos[gid, 1] - pw[1]) < hold
                and abs(xpos[gid, 2] - pw[2]) < hold and abs(xmat[gid, 2] - pw[3]) < hold
                and abs(xmat[gid, 5] - pw[4]) < hold and abs(xmat[gid, 8] - pw[5]) < hold):
            continue  # the wheel has not moved: its planes hold
        pw[0] = xpos[gid, 0]
        pw[1] = xpos[gid, 1]
        pw[2] = xpos[gid, 2]
        pw[3] = xmat[gid, 2]
        pw[4] = xmat[gid, 5]
        pw[5] = xmat[gid, 8]
        # MuJoCo (x, y, z up) -> site (x north, y east, z down): (x, -y, -z)
        cx = xpos[gid, 0]
        cy = -xpos[gid, 1]
        cz = -xpos[gid, 2]
        ax = xmat[gid, 2]
        ay = -xmat[gid, 5]
        az = -xmat[gid, 8]
        _rim_clearance(elev, res, ox, oy, cx, cy, cz, ax, ay, az, radius, half_width, profile, rim, tread, fk, cand)
        for k in range(nk):
            b = mocap[w, k]
            g = cand[k, 0] if k < cand.shape[0] else np.inf
            # off the map there is no ground (the height field ends at its edge too)
            u = (cand[k, 1] - ox) / res
            v = (cand[k, 2] - oy) / res
            if not (0.0 <= u <= elev.shape[0] - 1 and 0.0 <= v <= elev.shape[1] - 1):
                g = np.inf
            gap[w, k] = g
            on = bits[w, k] if math.isfinite(g) else 0
            geom_ca[planes[0, w, k]] = on
            body_ca[planes[1, w, k]] = on
            if not math.isfinite(g):
                pos[b, 0] = xpos[gid, 0]
                pos[b, 1] = xpos[gid, 1]
                pos[b, 2] = xpos[gid, 2] - 10.0
                quat[b, 0] = 1.0
                quat[b, 1] = 0.0
                quat[b, 2] = 0.0
                quat[b, 3] = 0.0
                continue
            px = cand[k, 1]
            py = cand[k, 2]
            h = -cand[k, 3] - g  # the map's elevation under the rim point
            # the map's upward normal in MuJoCo axes: z = h(x, -y) -> (-h_x, +h_y, 1)
            nx = -cand[k, 4]
            ny = cand[k, 5]
            inv = 1.0 / math.sqrt(nx * nx + ny * ny + 1.0)
            nx *= inv
            ny *= inv
            nz = inv
            pos[b, 0] = px
            pos[b, 1] = -py
            pos[b, 2] = h
            # the rotation taking z to n: axis z x n, half-angle form
            qw = 1.0 + nz
            qx = -ny
            qy = nx
            qn = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy)
            quat[b, 0] = qw * qn
            quat[b, 1] = qx * qn
            quat[b, 2] = qy * qn
            quat[b, 3] = 0.0


class LocalGround:
    """The planes of a compiled scene built with :func:`add_local_ground`, placed on the
    terrain's height map: call :meth:`update` before each physics step."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, terrain, radius: float, every: int = 1,
                 width: float = 0.0, ellipsoid: bool = True, hold: float = 0.0):
        def gid(name):
            i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)
            if i < 0:
                raise ModelError(f"the scene has no geom {name!r} (was it built with add_local_ground?)")
            return i

        self.model, self.data = model, data
        #: physics steps between placements (the engine's loop reads it)
        self.every = int(every)
        if not (math.isfinite(hold) and hold >= 0.0):
            raise ArgumentError(f"the local ground's hold must be finite and >= 0, got {hold!r}")
        #: a wheel whose centre (m) and axle (its unit vector's components) moved less than
        #: this since its planes were placed keeps them (ContactSettings.ground_hold; 0: none)
        self.hold = float(hold)
        #: each wheel's centre and axle when its planes were placed (NaN: to be placed)
        self.placed = np.full((len(C.WHEEL_GEOMS), 6), np.nan)
        self.wheel_geoms = np.array([gid(n) for n in C.WHEEL_GEOMS], np.int64)
        self.plane_geoms = np.array([[gid(plane_name(w, k)) for k in range(PLANES_PER_WHEEL)] for w in C.WHEELS],
                                    np.int64)
        self.mocap = model.body_mocapid[model.geom_bodyid[self.plane_geoms]].astype(np.int64)
        self.elev = np.ascontiguousarray(terrain.elevation, float)
        self.res = float(terrain.resolution)
        self.ox, self.oy = (float(v) for v in terrain.origin)
        self.radius = float(radius)
        #: the wheel the kernel sweeps: radius, width (0: a disk) and tread shape, the
        #: deep model's wheel geom (an ellipsoid: its rounded tread; a cylinder: flat)
        self.half_width, self.profile = 0.5 * float(width), 1.0 if ellipsoid else 0.0
        self.rim, self.tread = rim_tables(self.radius, float(width), bool(ellipsoid), self.res)
        self.fk = np.empty((self.rim.shape[1], self.tread.shape[1]))
        self.cand = np.empty((2, 6))
        self.gap = np.full(self.mocap.shape, np.inf)
        # a parked plane is taken out of the collision (its conaffinity 0): MuJoCo's broad
        # phase pairs a plane on a world-welded body with every body, each step
        self.planes = np.array([self.plane_geoms, model.geom_bodyid[self.plane_geoms]], np.int64)
        self.bits = model.geom_conaffinity[self.plane_geoms].astype(np.int32)
        if np.any(model.body_conaffinity[self.planes[1]] != self.bits) or np.any(
                model.body_contype[self.planes[1]] != 0) or np.any(model.body_geomnum[self.planes[1]] != 1):
            raise ModelError("the local ground's planes need a body of their own each, colliding through conaffinity")
        self._geom_ca, self._body_ca = model.geom_conaffinity, model.body_conaffinity
        # MjData's arrays keep their memory for the data's life: bind the views once
        self._xpos, self._xmat = data.geom_xpos, data.geom_xmat
        self._pos, self._quat = data.mocap_pos, data.mocap_quat

    def update(self) -> None:
        """Place the planes of every wheel that moved (by :attr:`hold` or more) since its
        planes were placed, from the wheel poses of the last forward pass."""
        _place_planes(self.elev, self.res, self.ox, self.oy, self._xpos, self._xmat, self.wheel_geoms, self.radius,
                      self.half_width, self.profile, self.rim, self.tread, self.fk, self.cand, self.mocap, self._pos,
                      self._quat, self.gap, self.planes, self.bits, self._geom_ca, self._body_ca, self.placed,
                      self.hold)

    def refresh(self) -> None:
        """Kinematics of the present state, then every wheel's planes: for a state set from
        outside (a reset, a placed rover) whose forward pass has not been made."""
        mujoco.mj_kinematics(self.model, self.data)
        self.placed[:] = np.nan
        self.update()
