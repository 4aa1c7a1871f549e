"""The terrain gate: the height-field collision of the rover's non-wheel parts, made only
while a part can reach the terrain before the next check.

Why. With the wheels on their local ground (:mod:`rehearsal.deep.local_ground`) the
height field still collides with every other rover part (body, deck, rockers, bogies,
steering housings, mast, antenna, arm: ~30 geoms), and MuJoCo's narrow phase visits every
one each step, since the field's bounding box spans the whole map: ~14 us of a ~72 us
step on the bundled terrain (``scripts/bench_deepsim.py --only cells``), for contacts
that almost never exist (a part on a rock is a COLLISION, :mod:`rehearsal.deep.collisions`).

How. Every time the local ground places its planes (``ContactSettings.ground_update_steps``
physics steps, before the step's collision), for each part: its axis-aligned box in the
world (MuJoCo's ``geom_aabb`` turned by the geom's pose), grown by the farthest any of its
points can move before the next check, ``g = v T + a_max T^2 / 2 + floor`` with ``T`` the
steps to the next check plus one (the poses are the last forward pass's, a step old) and
``v`` a bound on its points' speed from the joint velocities:
``|v_root| + |w_root| (|c - p_root| + r) + sum_j |qdot_j| (|c - a_j| + r)`` over the
part's ancestor joints ``j`` (anchor ``a_j``), ``c`` the box centre and ``r`` its half
diagonal. If the grown box's bottom is above every height-field vertex under the grown
box (an upper bound of the triangulated surface there: the maximum of blocks of
:data:`BLOCK` metres of vertices, precomputed), the part cannot touch the field before the
next check and its (part, terrain) pair is switched off; else on. Switching changes the
part's contype/conaffinity bits only where they meet the terrain's (bits the part shares
with other geoms, the arm against the body, move to a free bit those geoms also get), so
every other pair is the model's: :class:`TerrainGate` checks the whole pair table when it
is built. A part switched off has no contact to make (MuJoCo makes one only where the
geoms overlap: the terrain's margin is 0), so the physics is the same step for step, and
the results bit-identical, as long as the motion bound holds; a part found already
within reach when it is switched back on counts in :attr:`TerrainGate.late` (0 in every
case measured: the bench's cells sequence, the deep-sim tests).

Parameters: :data:`MAX_ACCELERATION`, :data:`FLOOR`, :data:`BLOCK`.
"""
from __future__ import annotations

import math

import mujoco
import numpy as np
from numba import njit

from rehearsal.errors import ModelError
from rehearsal.jit import INNER

#: Largest acceleration (m/s^2) any point of a part gains between two checks beyond what its
#: speed at the check implies. ESTIMATE: 3 g; the rover's parts are carried by the
#: suspension under gravity (a free fall is 1 g) and move on servo-limited joints;
#: at 8 steps (62.5 ms) it adds 5.7 cm to the reach.
MAX_ACCELERATION = 3.0 * 9.81
#: Reach added to every part's, m (float32 height data, the poses' rounding). ESTIMATE.
FLOOR = 0.01
#: Side of the blocks of height-field vertices whose maximum is precomputed, m (at least
#: one cell): coarser blocks are cheaper to scan and switch parts on farther from a rock.
BLOCK = 0.1


def _terrain_bits_free(model: mujoco.MjModel, n: int) -> list[int]:
    used = 0
    for g in range(model.ngeom):
        used |= int(model.geom_contype[g]) | int(model.geom_conaffinity[g])
    bits = [1 << b for b in range(31) if not used >> b & 1]
    if len(bits) < n:
        raise ModelError(f"the model uses {31 - len(bits)} of 31 contact bits; the terrain gate needs {n} more")
    return bits[:n]


def _pairs(ct: np.ndarray, ca: np.ndarray) -> np.ndarray:
    """MuJoCo's contype/conaffinity filter for every geom pair."""
    return ((ct[:, None] & ca[None, :]) != 0) | ((ct[None, :] & ca[:, None]) != 0)


@njit(cache=True)
def _block_max(z, b):
    """Maximum of each block of ``b`` x ``b`` vertices of the grid ``z`` (rows, cols)."""
    nr, nc = z.shape
    out = np.full(((nr + b - 1) // b, (nc + b - 1) // b), -np.inf)
    for r in range(nr):
        for c in range(nc):
            out[r // b, c // b] = max(out[r // b, c // b], z[r, c])
    return out


@njit(**INNER)
def _field_top(blocks, grid, shape, xlo, xhi, ylo, yhi):
    """An upper bound of the height field over [xlo, xhi] x [ylo, yhi]: the largest block
    maximum over the vertices that span it (-inf off the field). ``grid`` = (x0, y0, dx,
    dy) of the vertices, ``shape`` = (rows, cols, vertices a block side)."""
    x0, y0, dx, dy = grid[0], grid[1], grid[2], grid[3]
    nrow, ncol, b = shape[0], shape[1], shape[2]
    c0 = max(0, math.floor((xlo - x0) / dx))
    c1 = min(ncol - 1, math.ceil((xhi - x0) / dx))
    r0 = max(0, math.floor((ylo - y0) / dy))
    r1 = min(nrow - 1, math.ceil((yhi - y0) / dy))
    top = -np.inf
    for kr in range(r0 // b, r1 // b + 1):
        for kc in range(c0 // b, c1 // b + 1):
            top = max(top, blocks[kr, kc])
    return top


@njit(cache=True)
def _gate(parts, bits, anc_ptr, anc, bodies, body_ptr, body_geoms, blocks, grid, shape, root, t, reach0,
          geom_xpos, geom_xmat, aabb, xanchor, qvel, xpos, ct, ca, body_ct, body_ca, is_on):
    """Switch each part's terrain pair on or off (module docstring), and the bits of the
    parts' bodies to their geoms' union; the number of parts switched on that were already
    within reach of the field (the bound broken). ``bits`` rows: on contype, on conaffinity,
    off contype, off conaffinity; ``anc`` rows: ancestor joint, its dof; ``root`` = (root
    body, its free joint's first dof); reach = v t + ``reach0``."""
    root_b, root_v = root[0], root[1]
    vx, vy, vz = qvel[root_v], qvel[root_v + 1], qvel[root_v + 2]
    wx, wy, wz = qvel[root_v + 3], qvel[root_v + 4], qvel[root_v + 5]
    v_root = math.sqrt(vx * vx + vy * vy + vz * vz)
    w_root = math.sqrt(wx * wx + wy * wy + wz * wz)
    late = 0
    for i in range(parts.shape[0]):
        g = parts[i]
        # the world box: centre c = x + R a_c, half extents e = |R| h
        cx, cy, cz = geom_xpos[g, 0], geom_xpos[g, 1], geom_xpos[g, 2]
        ex = ey = ez = 0.0
        for j in range(3):
            ac, ah = aabb[g, j], aabb[g, 3 + j]
            m0, m1, m2 = geom_xmat[g, j], geom_xmat[g, 3 + j], geom_xmat[g, 6 + j]
            cx += m0 * ac
            cy += m1 * ac
            cz += m2 * ac
            ex += abs(m0) * ah
            ey += abs(m1) * ah
            ez += abs(m2) * ah
        rad = math.sqrt(aabb[g, 3] ** 2 + aabb[g, 4] ** 2 + aabb[g, 5] ** 2)
        # the speed bound of its points
        dpx = cx - xpos[root_b, 0]
        dpy = cy - xpos[root_b, 1]
        dpz = cz - xpos[root_b, 2]
        v = v_root + w_root * (math.sqrt(dpx * dpx + dpy * dpy + dpz * dpz) + rad)
        for a in range(anc_ptr[i], anc_ptr[i + 1]):
            jn = anc[0, a]
            ax = cx - xanchor[jn, 0]
            ay = cy - xanchor[jn, 1]
            az = cz - xanchor[jn, 2]
            v += abs(qvel[anc[1, a]]) * (math.sqrt(ax * ax + ay * ay + az * az) + rad)
        grow = v * t + reach0
        bottom = cz - ez
        on = not bottom - grow > _field_top(blocks, grid, shape, cx - ex - grow, cx + ex + grow, cy - ey - grow,
                                            cy + ey + grow)
        if on and not is_on[i] and not bottom > _field_top(blocks, grid, shape, cx - ex, cx + ex, cy - ey, cy + ey):
            late += 1  # switched back on with its own box (not grown) already within reach
        k = 0 if on else 2
        ct[g] = bits[k, i]
        ca[g] = bits[k + 1, i]
        is_on[i] = on
    _body_bits(bodies, body_ptr, body_geoms, ct, ca, body_ct, body_ca)
    return late


@njit(cache=True)
def _body_bits(bodies, body_ptr, body_geoms, ct, ca, body_ct, body_ca):
    """Each of ``bodies``' contype and conaffinity: the union of its geoms' (``body_geoms``
    from ``body_ptr[k]`` to ``body_ptr[k + 1]``), as MuJoCo's compiler makes them."""
    for k in range(bodies.shape[0]):
        bc = 0
        ba = 0
        for a in range(body_ptr[k], body_ptr[k + 1]):
            bc |= ct[body_geoms[a]]
            ba |= ca[body_geoms[a]]
        body_ct[bodies[k]] = bc
        body_ca[bodies[k]] = ba


class TerrainGate:
    """The terrain gate of a compiled deep-sim scene (module docstring): :meth:`update`
    before a step's collision; every part's pair on until the first update, and after
    :meth:`all_on` (a state set from outside). The field's heights are read once, here: a
    height field edited afterwards (:func:`rehearsal.model.scene.set_hfield`) needs a new gate."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, terrain_geom: int, parts, root_body: int, *,
                 max_acceleration: float = MAX_ACCELERATION, floor: float = FLOOR, block: float = BLOCK):
        m = model
        for name, v in (("max_acceleration", max_acceleration), ("floor", floor), ("block", block)):
            if not (math.isfinite(v) and v >= 0.0):
                raise ModelError(f"terrain gate {name} must be finite and >= 0, got {v!r}")
        if int(m.geom_type[terrain_geom]) != int(mujoco.mjtGeom.mjGEOM_HFIELD):
            raise ModelError(f"terrain gate: geom {terrain_geom} is not a height field")
        self.model, self.data = model, data
        self.terrain = int(terrain_geom)
        self.parts = np.asarray(sorted(int(g) for g in parts), np.int64)
        self.accel, self.floor = float(max_acceleration), float(floor)
        ct0 = m.geom_contype.astype(np.int64)
        ca0 = m.geom_conaffinity.astype(np.int64)
        before = _pairs(ct0, ca0)
        # the part bits that meet the terrain's; where another geom (not the terrain) uses
        # the same bit against the part, the part's switched-off state carries a free bit
        # in its place and that geom gets it too
        tct, tca = int(ct0[self.terrain]), int(ca0[self.terrain])
        ct, ca = ct0.copy(), ca0.copy()
        spare: dict[tuple[str, int], int] = {}
        need = []
        for i, g in enumerate(self.parts):
            for side, mine, theirs in (("ct", int(ct0[g]), tca), ("ca", int(ca0[g]), tct)):
                for bit in (1 << k for k in range(31)):
                    if mine & bit and theirs & bit:
                        need.append((i, side, bit))
        free = iter(_terrain_bits_free(m, len({(s, b) for _, s, b in need})))
        swaps = []  # (part index, side, bit cleared, bit set in its place or 0)
        for i, side, bit in need:
            g = self.parts[i]
            others = ca0 if side == "ct" else ct0
            users = [h for h in range(m.ngeom) if h != self.terrain and others[h] & bit and before[g, h]]
            rep = 0
            if users:
                if (side, bit) not in spare:
                    spare[side, bit] = next(free)
                rep = spare[side, bit]
                for h in users:
                    if side == "ct":
                        ca[h] |= rep
                    else:
                        ct[h] |= rep
            swaps.append((i, side, bit, rep))
        off_ct, off_ca = ct[self.parts].copy(), ca[self.parts].copy()
        for i, side, bit, rep in swaps:
            if side == "ct":
                off_ct[i] = (off_ct[i] & ~bit) | rep
            else:
                off_ca[i] = (off_ca[i] & ~bit) | rep
        on_ct, on_ca = ct[self.parts].copy(), ca[self.parts].copy()
        # every pair but (part, terrain) as the model's, in either state of every part
        want = before.copy()
        want[self.parts, self.terrain] = want[self.terrain, self.parts] = False
        off = ct.copy(), ca.copy()
        off[0][self.parts], off[1][self.parts] = off_ct, off_ca
        on_pairs = _pairs(ct, ca)
        if not np.array_equal(on_pairs, before):
            raise ModelError("terrain gate: the spare contact bits change a pair of the model")
        for i, g in enumerate(self.parts):
            mixed = ct.copy(), ca.copy()
            mixed[0][g], mixed[1][g] = off_ct[i], off_ca[i]
            p = _pairs(*mixed)
            exp = before.copy()
            exp[g, self.terrain] = exp[self.terrain, g] = False
            if not np.array_equal(p, exp):
                raise ModelError(f"terrain gate: switching geom {g} off changes a pair other than its terrain pair")
        if not np.array_equal(_pairs(*off), want):
            raise ModelError("terrain gate: the parts switched off change a pair other than their terrain pairs")
        m.geom_contype[:] = ct
        m.geom_conaffinity[:] = ca
        # the parts' bodies: their bits are the union of their geoms' (as the compiler makes
        # them), kept so as the parts switch: the broad phase filters body pairs first
        self.bodies = np.unique(m.geom_bodyid[self.parts]).astype(np.int64)
        geoms = [np.flatnonzero(m.geom_bodyid == b) for b in self.bodies]
        self.body_ptr = np.cumsum([0] + [len(g) for g in geoms]).astype(np.int64)
        self.body_geoms = np.concatenate(geoms).astype(np.int64)
        for b, g in zip(self.bodies, geoms):
            if (int(m.body_contype[b]), int(m.body_conaffinity[b])) != (int(np.bitwise_or.reduce(ct0[g])),
                                                                         int(np.bitwise_or.reduce(ca0[g]))):
                raise ModelError(f"terrain gate: body {b}'s contact bits are not its geoms' union")
        for g, (c1, a1) in enumerate(zip(ct, ca)):  # the spare bits given to other geoms
            m.body_contype[m.geom_bodyid[g]] |= c1
            m.body_conaffinity[m.geom_bodyid[g]] |= a1
        self.bits = np.array([on_ct, on_ca, off_ct, off_ca], np.int32)
        self.is_on = np.ones(len(self.parts), np.bool_)
        #: parts switched back on already within reach of the field (the motion bound broken)
        self.late = 0
        # each part's ancestor joints (hinge and slide: one dof each) up to the root body
        jnt, dof, ptr = [], [], [0]
        for g in self.parts:
            b = int(m.geom_bodyid[g])
            while b != root_body and b != 0:
                for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b]):
                    if int(m.jnt_type[j]) not in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)):
                        raise ModelError(f"terrain gate: joint {j} below the root is neither hinge nor slide")
                    jnt.append(j)
                    dof.append(int(m.jnt_dofadr[j]))
                b = int(m.body_parentid[b])
            if b != root_body:
                raise ModelError(f"terrain gate: geom {g} is not on the root body's subtree")
            ptr.append(len(jnt))
        self.anc_ptr, self.anc = np.asarray(ptr, np.int64), np.array([jnt, dof], np.int64).reshape(2, -1)
        rj = int(m.body_jntadr[root_body])
        if m.body_jntnum[root_body] != 1 or int(m.jnt_type[rj]) != int(mujoco.mjtJoint.mjJNT_FREE):
            raise ModelError("terrain gate: the root body needs exactly one free joint")
        self.root = np.array([root_body, m.jnt_dofadr[rj]], np.int64)
        # the field's vertices in the world (its geom axis-aligned: scene.build_model)
        mujoco.mj_kinematics(m, data)
        if not np.allclose(data.geom_xmat[self.terrain], np.eye(3).ravel()):
            raise ModelError("terrain gate: the height field's geom is turned; the gate needs it axis-aligned")
        hid = int(m.geom_dataid[self.terrain])
        nrow, ncol = int(m.hfield_nrow[hid]), int(m.hfield_ncol[hid])
        sx, sy, sz, _ = (float(v) for v in m.hfield_size[hid])
        adr = int(m.hfield_adr[hid])
        z = m.hfield_data[adr:adr + nrow * ncol].reshape(nrow, ncol).astype(float) * sz
        z += float(data.geom_xpos[self.terrain][2])
        px, py = float(data.geom_xpos[self.terrain][0]), float(data.geom_xpos[self.terrain][1])
        dx, dy = 2.0 * sx / (ncol - 1), 2.0 * sy / (nrow - 1)
        b = max(1, int(block / max(dx, dy)))
        self.grid = np.array([px - sx, py - sy, dx, dy])
        self.shape = np.array([nrow, ncol, b], np.int64)
        self.blocks = _block_max(z, b)
        self._ct, self._ca = m.geom_contype, m.geom_conaffinity
        self._body_ct, self._body_ca = m.body_contype, m.body_conaffinity
        self._aabb = m.geom_aabb
        self._xpos, self._xmat, self._xanchor, self._qvel = data.geom_xpos, data.geom_xmat, data.xanchor, data.qvel
        self._body_xpos = data.xpos
        self._opt = m.opt  # bound once (each ``model.opt`` builds a wrapper); the step read at each update

    def update(self, steps: int) -> None:
        """Switch the parts for the next ``steps`` physics steps, from the last forward pass
        (a step behind the state: the reach covers ``steps + 1``)."""
        t = (steps + 1) * self._opt.timestep
        self.late += _gate(self.parts, self.bits, self.anc_ptr, self.anc, self.bodies, self.body_ptr,
                           self.body_geoms, self.blocks, self.grid, self.shape, self.root, t,
                           0.5 * self.accel * t * t + self.floor, self._xpos, self._xmat, self._aabb, self._xanchor,
                           self._qvel, self._body_xpos, self._ct, self._ca, self._body_ct, self._body_ca, self.is_on)

    def all_on(self) -> None:
        """Every part's terrain pair on (a state set from outside: no bound to go by)."""
        self._ct[self.parts] = self.bits[0]
        self._ca[self.parts] = self.bits[1]
        _body_bits(self.bodies, self.body_ptr, self.body_geoms, self._ct, self._ca, self._body_ct, self._body_ca)
        self.is_on[:] = True

    @property
    def switched_off(self) -> int:
        return int(np.count_nonzero(~self.is_on))
