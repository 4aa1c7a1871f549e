"""Deep-sim's local ground: the wheels against planes fitted to the height map under them,
cross-checked against the analytic ground and against MuJoCo's height-field contact."""
import math

import mujoco
import numpy as np
import pytest

from rehearsal.deep import arm as deepsim_arm
from rehearsal.deep.contact import HFIELD_CONTACT, ContactSettings, build_deep_model
from rehearsal.deep.engine import DeepSim, DeepSimParams
from rehearsal.deep.local_ground import PLANES_PER_WHEEL, LocalGround
from rehearsal.errors import ArgumentError, ModelError
from rehearsal.model import constants as C
from rehearsal.model.terrain import Terrain
from rehearsal.sequence import parse

ROUGH = "fractal:rms=0.02,seed=1"


def cmd(text):
    return parse(text).commands[0]


def sim_on(terrain, **contact):
    return DeepSim(terrain, params=DeepSimParams(contact=ContactSettings(**contact)))


def wheel_contact_pairs(sim):
    """(wheel index, other geom) of every contact a wheel makes."""
    d, phys = sim.data, sim.physics
    out = []
    for k in range(d.ncon):
        g = tuple(int(v) for v in d.contact.geom[k])
        for a, b in (g, g[::-1]):
            w = np.flatnonzero(phys.wheel_geoms == a)
            if w.size:
                out.append((int(w[0]), b))
    return out


def test_planes_lie_on_an_analytic_slope():
    """On a plane the fitted planes are the plane itself: its normal, through its surface."""
    slope, aspect = math.radians(12.0), math.radians(30.0)
    terrain = Terrain.load("plane:slope=12,aspect=30")
    sim = sim_on(terrain)
    sim.reset((0.0, 0.0, 0.4))
    g, d = sim.ground, sim.data
    # the terrain falls toward the aspect: site gradient of the elevation, in MuJoCo axes (x, -y, up)
    grad = -math.tan(slope) * np.array([math.cos(aspect), math.sin(aspect)])
    normal = np.array([-grad[0], grad[1], 1.0]) / math.sqrt(1.0 + grad @ grad)
    for w in range(len(C.WHEELS)):
        b = g.mocap[w, 0]
        assert math.isfinite(g.gap[w, 0]) and abs(g.gap[w, 0]) < 2e-3  # the wheel rests on it
        z_axis = np.empty(9)
        mujoco.mju_quat2Mat(z_axis, d.mocap_quat[b])
        assert np.allclose(z_axis.reshape(3, 3)[:, 2], normal, atol=1e-9)
        x, y, z = d.mocap_pos[b]
        assert z == pytest.approx(float(terrain.elevation_at(x, -y)), abs=1e-9)
        assert not math.isfinite(g.gap[w, 1])  # one minimum on a plane: the second plane is parked
        assert d.mocap_pos[g.mocap[w, 1], 2] < d.geom_xpos[g.wheel_geoms[w], 2] - 5.0


@pytest.mark.parametrize("cells", [0.05, 0.02])
def test_wheels_touch_only_their_planes_at_any_resolution(cells):
    """The wheels never meet the height field, each meets its own planes (at most two
    contacts), whatever the cell size: the cost the height field grew with is gone."""
    terrain = Terrain.load(f"{ROUGH},resolution={cells}")
    sim = sim_on(terrain)
    sim.reset((0.0, 0.0, 0.0))
    sim.run(cmd("DRIVE distance=0.3"))
    pairs = wheel_contact_pairs(sim)
    planes = sim.ground.plane_geoms
    assert sorted({w for w, _ in pairs}) == list(range(6))
    for w, other in pairs:
        assert other in planes[w], (w, other)
    counts = sim.physics.contact_counts()
    assert np.all((counts >= 1) & (counts <= PLANES_PER_WHEEL)), counts


def test_body_and_arm_still_collide_with_the_height_field():
    model = build_deep_model("plane:slope=0,aspect=0")
    data = mujoco.MjData(model)
    terrain = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, C.TERRAIN_GEOM)
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "body")
    data.qpos[2] = 0.05  # the chassis box sunk into the ground
    mujoco.mj_forward(model, data)
    pairs = {tuple(sorted(int(v) for v in data.contact.geom[k])) for k in range(data.ncon)}
    assert tuple(sorted((terrain, body))) in pairs
    wheels = {mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, n) for n in C.WHEEL_GEOMS}
    assert not any(terrain in p and wheels & set(p) for p in pairs)  # the wheels: excluded


def test_local_ground_agrees_with_the_height_field_on_rough_ground():
    """Two independent contact computations, the same drive: MuJoCo's ellipsoid against
    the height field's prisms, and against planes from the rim-contact kernel."""
    terrain = Terrain.load(ROUGH)
    seq = [cmd("DRIVE distance=1.5"), cmd("ARC radius=3 length=1.0"), cmd("TURN angle=40")]
    ends = {}
    for name, contact in (("hfield", HFIELD_CONTACT), ("local", ContactSettings())):
        sim = DeepSim(terrain, params=DeepSimParams(contact=contact))
        sim.reset((0.0, 0.0, 0.0))
        ends[name] = [sim.run(c) for c in seq]
    for h, loc in zip(ends["hfield"], ends["local"]):
        assert h.status == loc.status == "done"
        a, b = h.end_pose, loc.end_pose
        assert np.linalg.norm(a.position - b.position) < 5e-3, (h.name, a.position, b.position)
        for q in ("heading", "pitch", "roll"):
            assert abs(getattr(a, q) - getattr(b, q)) < math.radians(0.2), (h.name, q)
        assert abs(h.duration - loc.duration) < 1.0


@pytest.mark.parametrize("contact", [ContactSettings(), HFIELD_CONTACT], ids=["planes", "hfield"])
def test_a_wheel_climbs_a_step_edge(contact):
    """A 12 cm step (0.9 wheel radii; MER climbs 20 cm) at 2 cm cells: on the planes the
    front wheels roll over the edge (the crease's contact normal) and the drive ends on
    its distance. MuJoCo's ellipsoid against the height field's 2 cm face stalled there
    (STALLED, 0.17 m of 1.5) while the drives had no motor inertia (its wheels chattered
    at the face, mjcf/mer/README.md "drive joint armature"); now it climbs too."""
    sim = DeepSim(Terrain.load("step:height=0.12,x=0.9,resolution=0.02,size=6"),
                  params=DeepSimParams(contact=contact))
    sim.reset((0.0, 0.0, 0.0))
    out = sim.run(cmd("DRIVE distance=1.5"))
    assert out.status == "done" and out.reason == "distance_reached" and out.alerts == ()
    assert out.end_pose.position[0] > 1.2  # on top: rover origin past the edge
    wheels = out.states[-1].wheel_centers
    assert np.all(wheels[[0, 3], 2] < -0.12)  # front wheels up on the step (z down)


def test_settings_are_checked_and_the_ground_needs_its_planes():
    with pytest.raises(ArgumentError, match="wheel_ground"):
        ContactSettings(wheel_ground="mesh")
    with pytest.raises(ArgumentError, match="ground_update_steps"):
        ContactSettings(ground_update_steps=0)
    for bad in (-1e-6, float("nan"), float("inf"), "1e-6"):
        with pytest.raises(ArgumentError, match="ground_hold"):
            ContactSettings(ground_hold=bad)
    model = build_deep_model("plane:slope=0,aspect=0", settings=HFIELD_CONTACT)
    with pytest.raises(ModelError, match="add_local_ground"):
        LocalGround(model, mujoco.MjData(model), Terrain.load("plane:slope=0,aspect=0"), 0.13)
    assert DeepSim("plane:slope=0,aspect=0", params=DeepSimParams(contact=HFIELD_CONTACT)).ground is None


def test_descending_a_step_agrees_with_the_height_field():
    """Down the same 12 cm step (the wheels drop off the edge onto planes laid on the
    ground below before they land): both contacts end within 5 mm and 0.2 deg."""
    terrain = Terrain.load("step:height=0.12,x=0.9,resolution=0.02,size=6")
    ends = []
    for contact in (HFIELD_CONTACT, ContactSettings()):
        sim = DeepSim(terrain, params=DeepSimParams(contact=contact))
        sim.reset((1.8, 0.0, math.pi))
        out = sim.run(cmd("DRIVE distance=1.5"))
        assert out.status == "done" and out.reason == "distance_reached" and out.alerts == ()
        ends.append(out.end_pose)
    a, b = ends
    assert a.position[0] < 0.6  # down on the low side
    assert np.linalg.norm(a.position - b.position) < 5e-3
    turn = abs(math.remainder(a.heading - b.heading, 2.0 * math.pi))  # headings near +-pi
    assert abs(a.pitch - b.pitch) < math.radians(0.2) and turn < math.radians(0.2)


def _planes(sim):
    d, g = sim.data, sim.ground
    return d.mocap_pos[g.mocap].copy(), d.mocap_quat[g.mocap].copy(), g.gap.copy()


def test_a_wheel_that_has_not_moved_keeps_its_planes():
    """Held wheels: a placement places only the wheels that moved more than the hold
    since their planes were placed; refresh() (a state set from outside) places all."""
    sim = sim_on(ROUGH)
    sim.reset((0.0, 0.0, 0.0))
    g, d = sim.ground, sim.data
    assert g.hold == ContactSettings().ground_hold > 0.0
    g.refresh()  # the planes of this state (the reset's last placement was a step before it)
    planes = _planes(sim)
    placed = g.placed.copy()
    assert np.all(np.isfinite(placed))
    d.mocap_pos[g.mocap] += 0.5  # moved by hand: a placement of a held wheel would undo it
    g.update()
    assert np.array_equal(g.placed, placed)
    assert np.allclose(d.mocap_pos[g.mocap], planes[0] + 0.5)
    # one wheel moved by more than the hold: its planes alone are placed again
    wheel = g.wheel_geoms[2]
    d.geom_xpos[wheel, 0] += 3.0 * g.hold
    g.update()
    moved = np.zeros(len(C.WHEELS), bool)
    moved[2] = True
    assert np.array_equal(np.any(g.placed != placed, axis=1), moved)
    assert np.allclose(d.mocap_pos[g.mocap[~moved]], planes[0][~moved] + 0.5)
    assert np.abs(d.mocap_pos[g.mocap[2]] - planes[0][2]).max() < 1e-3  # from the map again, 3 um on
    g.refresh()  # every wheel from the map, at the state's own poses
    now = _planes(sim)
    for a, b in zip(now, planes):
        assert np.array_equal(a, b)


def test_the_hold_at_zero_places_every_wheel_each_time():
    sim = sim_on(ROUGH, ground_hold=0.0)
    sim.reset((0.0, 0.0, 0.0))
    g, d = sim.ground, sim.data
    g.update()
    planes = _planes(sim)
    d.mocap_pos[g.mocap] += 0.5
    g.update()  # nothing moved, every wheel placed again: the planes from the map
    for a, b in zip(_planes(sim), planes):
        assert np.array_equal(a, b)


def test_held_planes_change_a_parked_arm_move_by_micrometres():
    """Parked, the wheels drift 0.1-1 um between placements and keep their planes: an arm
    move ends where it ends with every wheel placed at every placement."""
    ends = {}
    for hold in (0.0, ContactSettings().ground_hold):
        sim = sim_on(ROUGH, ground_hold=hold)
        deepsim_arm.install(sim)
        sim.reset((0.0, 0.0, 0.3))
        out = sim.run(cmd("IDD_UNSTOW"))
        assert out.status == "done", out.details
        ends[hold] = out
    a, b = (ends[h] for h in ends)
    assert np.linalg.norm(a.end_pose.position - b.end_pose.position) < 2e-5
    for q in ("heading", "pitch", "roll"):
        assert abs(getattr(a.end_pose, q) - getattr(b.end_pose, q)) < 1e-5
    assert np.abs(np.asarray(a.details["idd_deg"]) - np.asarray(b.details["idd_deg"])).max() < 1e-3
