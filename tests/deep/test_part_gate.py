"""The terrain gate (rehearsal.deep.part_gate): the non-wheel parts' height-field pairs
switched off only while a part cannot reach the field, every other pair the model's, and
the rehearsal bit-identical to one without the gate, a part hitting a rock included."""
from __future__ import annotations

import mujoco
import numpy as np
import pytest

from rehearsal.alerts import Code
from rehearsal.deep.contact import ContactSettings
from rehearsal.deep.engine import DeepSim, DeepSimParams
from rehearsal.deep.part_gate import MAX_ACCELERATION
from rehearsal.errors import ModelError
from rehearsal.model.terrain import Terrain
from rehearsal.sequence import parse

NO_GATE = DeepSimParams(contact=ContactSettings(part_gate=False))


def pairs(ct, ca):
    ct, ca = np.asarray(ct, np.int64), np.asarray(ca, np.int64)
    return ((ct[:, None] & ca[None, :]) != 0) | ((ct[None, :] & ca[:, None]) != 0)


def rock_field(height: float) -> Terrain:
    """Flat ground, one dome-shaped rock of ``height`` under the stowed arm's path
    (tests/deep/test_collisions.py), 2.5 cm cells."""
    res, n, origin = 0.025, 161, (-1.0, -2.0)
    x, y = origin[0] + res * np.arange(n), origin[1] + res * np.arange(n)
    X, Y = np.meshgrid(x, y, indexing="ij")
    r = np.hypot(X - 1.5, Y + 0.06)
    return Terrain.from_array(height * np.sqrt(np.clip(1.0 - (r / 0.12) ** 2, 0.0, None)), res, origin)


def samples(out):
    return np.array([np.r_[s.t, s.pose.position, s.pose.heading, s.pose.pitch, s.pose.roll, s.pose.rocker,
                           s.pose.bogie, s.steer, s.idd, s.wheel_centers.ravel(), s.in_contact] for s in out.states])


def test_a_part_hitting_a_rock_is_bit_identical_with_and_without_the_gate():
    terrain = rock_field(0.20)
    cmd = parse("DRIVE distance=1.5 timeout=200").commands[0]
    outs = []
    for params in (None, NO_GATE):
        sim = DeepSim(terrain, params=params)
        sim.reset((0.0, 0.0, 0.0))
        outs.append((sim, sim.run(cmd)))
    (gated, a), (plain, b) = outs
    assert plain.gate is None and gated.gate is not None
    assert Code.COLLISION in [x.code for x in a.alerts]  # the arm did touch the rock
    np.testing.assert_array_equal(samples(a), samples(b))
    assert [x.message for x in a.alerts] == [x.message for x in b.alerts]
    np.testing.assert_array_equal(gated.data.qpos, plain.data.qpos)
    assert gated.gate.late == 0
    # at the end, over the rock, the parts far from it are out of reach: the gate did switch
    assert gated.gate.switched_off >= len(gated.gate.parts) - 4


def test_the_cells_sequence_start_is_bit_identical_with_and_without_the_gate():
    """The bundled terrain (the bench's cells case): the first metres of the example's drives."""
    from rehearsal.examples import default_terrain

    bundled_terrain = default_terrain()
    cmds = parse("DRIVE distance=1.0\nARC radius=8.0 length=0.5\nTURN angle=20\n").commands
    runs = []
    for params in (None, NO_GATE):
        sim = DeepSim(bundled_terrain, params=params)
        sim.reset((0.0, 0.0, 0.0))
        runs.append((sim, [sim.run(c) for c in cmds]))
    for a, b in zip(runs[0][1], runs[1][1]):
        np.testing.assert_array_equal(samples(a), samples(b))
    assert runs[0][0].gate.late == 0


def test_a_part_is_switched_off_only_out_of_reach_of_the_field():
    """Flat ground at rest: a part is off where its box is higher above the ground than
    the reach (the floor raised so that some parts are within it), on where lower."""
    sim = DeepSim(Terrain.load("plane:slope=0,aspect=0"))
    sim.reset((0.0, 0.0, 0.0))
    m, d, gate = sim.model, sim.data, sim.gate
    gate.floor = 0.15
    mujoco.mj_kinematics(m, d)
    gate.update(8)
    t = 9 * m.opt.timestep
    reach = 0.5 * MAX_ACCELERATION * t * t + gate.floor  # at rest: no speed term (below 1 cm here)
    ground = float(d.geom_xpos[gate.terrain][2])
    on, off = 0, 0
    for i, g in enumerate(gate.parts):
        R, box = d.geom_xmat[g].reshape(3, 3), m.geom_aabb[g]
        bottom = d.geom_xpos[g][2] + R[2] @ box[:3] - np.abs(R[2]) @ box[3:]
        clearance = bottom - ground
        if clearance < reach - 0.01:
            assert gate.is_on[i], (i, clearance, reach)
            on += 1
        elif clearance > reach + 0.02:
            assert not gate.is_on[i], (i, clearance, reach)
            off += 1
    assert on >= 4 and off >= 4  # both sides of the rule are exercised
    for i, g in enumerate(gate.parts):  # the switched states are the ones built
        k = 0 if gate.is_on[i] else 2
        assert (m.geom_contype[g], m.geom_conaffinity[g]) == tuple(gate.bits[k:k + 2, i])


def test_switching_changes_no_pair_but_the_parts_terrain_pairs():
    terrain = Terrain.load("plane:slope=0,aspect=0")
    plain = DeepSim(terrain, params=NO_GATE).model
    sim = DeepSim(terrain)
    m, gate = sim.model, sim.gate
    before = pairs(plain.geom_contype, plain.geom_conaffinity)
    gate.all_on()
    np.testing.assert_array_equal(pairs(m.geom_contype, m.geom_conaffinity), before)
    ct, ca = m.geom_contype.copy(), m.geom_conaffinity.copy()
    ct[gate.parts], ca[gate.parts] = gate.bits[2], gate.bits[3]
    want = before.copy()
    want[gate.parts, gate.terrain] = want[gate.terrain, gate.parts] = False
    assert before[gate.parts, gate.terrain].all()  # each part did collide with the field
    np.testing.assert_array_equal(pairs(ct, ca), want)
    # the bodies' bits follow their geoms' union as the parts switch (the broad phase's
    # filter): all off after a reset on flat ground, all on after all_on
    sim.reset((0.0, 0.0, 0.0))
    assert gate.switched_off == len(gate.parts)
    for state in ("off", "on"):
        if state == "on":
            gate.all_on()
        for b in range(m.nbody):
            g = np.flatnonzero(m.geom_bodyid == b)
            union = [int(np.bitwise_or.reduce(x[g])) if len(g) else 0 for x in (m.geom_contype, m.geom_conaffinity)]
            bits = [int(m.body_contype[b]), int(m.body_conaffinity[b])]
            if b in gate.bodies:
                assert bits == union, (state, b)
            else:
                assert union[0] & ~bits[0] == 0 and union[1] & ~bits[1] == 0, (state, b)


def test_the_height_field_only_and_bad_parameters():
    terrain = Terrain.load("plane:slope=0,aspect=0")
    sim = DeepSim(terrain, params=DeepSimParams(contact=ContactSettings(wheel_ground="hfield")))
    assert sim.gate is None  # the wheels on the height field: no gate
    from rehearsal.deep.part_gate import TerrainGate

    local = DeepSim(terrain, params=NO_GATE)
    with pytest.raises(ModelError, match="max_acceleration"):
        TerrainGate(local.model, local.data, local.physics.terrain_geom, np.flatnonzero(local.collision_watch.parts), local.physics.body,
                    max_acceleration=-1.0)
    with pytest.raises(ModelError, match="not a height field"):
        TerrainGate(local.model, local.data, local.physics.wheel_geoms[0], np.flatnonzero(local.collision_watch.parts), local.physics.body)
