"""Deep-sim's collision watch: rover parts other than the wheels touching the terrain
during a drive (the chassis: body, solar deck, rockers, bogies, steering housings; and
the arm, stowed or not), which deep-sim reports as COLLISION, as quick-sim's MuJoCo
check does for the same parts along its settled path.

What counts. A MuJoCo contact between the terrain and a non-wheel rover geom deeper
than :data:`DEPTH_TOL` at an 8 Hz sample (the update rate of the executive). Wheels on the ground are the intended
contacts; so is an instrument on its target during IDD_PLACE, which is why the engine
watches mobility commands only. For each part the watch keeps the first touch (time,
site-frame place) and the deepest contact with the largest normal force seen.
"""
from __future__ import annotations

import copy
from dataclasses import dataclass

import mujoco
import numpy as np
from numba import njit

from rehearsal.model import constants as C
from rehearsal.model import frames
from rehearsal.model.mjcf import name_id, subtree_bodies

#: A contact deeper than this (m) is a collision. Zero: MuJoCo makes a contact only where
#: geoms overlap, and a part pushed against a rock settles a fraction of a millimetre into
#: it whatever the force (the stowed arm shoved aside by a rock: 0.1-0.2 mm at hundreds of
#: newtons), so any contact of a non-wheel part is one.
DEPTH_TOL = 0.0


@njit(cache=True)
def _touches_terrain(geom, ncon, terrain, parts) -> bool:
    """Whether any of the first ``ncon`` contacts is between the terrain and a part."""
    for k in range(ncon):
        g0, g1 = geom[k, 0], geom[k, 1]
        if (g0 == terrain and parts[g1]) or (g1 == terrain and parts[g0]):
            return True
    return False


@dataclass
class PartTouch:
    """One part's contact with the terrain over a command: its first touch (t s into the
    command, site-frame point) and the deepest penetration (m) and largest normal force (N)."""

    part: str
    arm: bool
    t: float
    point: np.ndarray
    depth: float
    force: float


class CollisionWatch:
    """Which non-wheel rover geoms touch the terrain, sample by sample."""

    def __init__(self, model: mujoco.MjModel):
        m, obj = model, mujoco.mjtObj
        self.m = m
        self.terrain = name_id(m, obj.mjOBJ_GEOM, C.TERRAIN_GEOM)
        rover = set(subtree_bodies(m, name_id(m, obj.mjOBJ_BODY, C.ROVER_BODY)))
        arm = set(subtree_bodies(m, name_id(m, obj.mjOBJ_BODY, C.IDD_BASE_BODY)))
        wheels = {name_id(m, obj.mjOBJ_GEOM, g) for g in C.WHEEL_GEOMS}
        self.parts = np.zeros(m.ngeom, bool)
        self.is_arm = np.zeros(m.ngeom, bool)
        for g in range(m.ngeom):
            if (m.geom_contype[g] or m.geom_conaffinity[g]) and m.geom_bodyid[g] in rover and g not in wheels:
                self.parts[g] = True
                self.is_arm[g] = m.geom_bodyid[g] in arm
        self.names = [mujoco.mj_id2name(m, obj.mjOBJ_GEOM, g) or f"geom{g}" for g in range(m.ngeom)]
        self.touches: dict[int, PartTouch] = {}
        self._force = np.zeros(6)

    def reset(self) -> None:
        self.touches = {}

    def sample(self, d: mujoco.MjData, t: float) -> None:
        """Record the contacts of the current state (forward pass done) at command time t."""
        n = d.ncon
        if n == 0:
            return
        g = np.asarray(d.contact.geom)[:n]
        if not _touches_terrain(g, n, self.terrain, self.parts):  # the usual sample: wheels alone
            return
        dist = np.asarray(d.contact.dist)[:n]
        other = np.where(g[:, 0] == self.terrain, g[:, 1], np.where(g[:, 1] == self.terrain, g[:, 0], -1))
        hit = [k for k in np.flatnonzero((other >= 0) & (dist < -DEPTH_TOL)) if self.parts[int(other[k])]]
        if not hit:
            return
        # the contact forces of this state: a forward pass on a scratch copy (the stepping
        # data holds the last step's constraint forces, and is left as it is)
        scratch = copy.copy(d)
        mujoco.mj_forward(self.m, scratch)
        for k in hit:
            part = int(other[k])
            mujoco.mj_contactForce(self.m, scratch, int(k), self._force)
            depth, force = float(-dist[k]), float(abs(self._force[0]))
            seen = self.touches.get(part)
            if seen is None:
                point = frames.mj_to_site(np.asarray(d.contact.pos[k]))
                self.touches[part] = PartTouch(self.names[part], bool(self.is_arm[part]), t, point, depth, force)
            else:
                seen.depth, seen.force = max(seen.depth, depth), max(seen.force, force)

    def first(self) -> list[PartTouch]:
        """The parts that touched, first touch first."""
        return sorted(self.touches.values(), key=lambda p: (p.t, p.part))
