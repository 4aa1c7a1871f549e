"""The Foxglove 3D scene in the MCAP: terrain, rover and target entities, per-body
transforms at every sample that put the arm's tool where the flight-software kinematics
do, separate frame trees for quick and deep, and the epoch time base."""
from __future__ import annotations

import json

import numpy as np
import pytest

from rehearsal.alerts import Alert, Code, Severity
from rehearsal.examples import default_terrain
from rehearsal.kinematics import idd
from rehearsal.model import constants as C
from rehearsal.model.mjcf import rover_model
from rehearsal.model.terrain import Terrain
from rehearsal.outputs import scene3d
from rehearsal.outputs.epoch import parse_epoch
from rehearsal.outputs.telemetry import read_mcap, write_mcap
from rehearsal.sequence import parse_source
from rehearsal.state import Pose, RoverState

N = 40
SEQUENCE = """START x=0 y=0 heading=0
GOTO_WAYPOINT x=2 y=1 tolerance=0.3
IDD_PLACE tool=MI target=0.9,0.1,0.2 normal=0,0,-1 standoff=0.01 frame=rover
"""


def quat_mat(q):
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def states(n=N, offset=0.0):
    t = np.linspace(0.0, 60.0, n)
    out = []
    for k in range(n):
        s = k / (n - 1)
        pose = Pose(np.array([2.0 * s + offset, 1.0 * s, -0.4 - 0.05 * s]), 0.4 * s, 0.1 * np.sin(3 * s),
                    -0.08 * s, rocker=(0.05 * s, -0.05 * s), bogie=(0.03 * s, -0.02 * s))
        out.append(RoverState(t=float(t[k]), pose=pose, command_index=0 if s < 0.5 else 1,
                              steer=np.full(4, 0.2 * s), idd=np.array([0.3, -0.4, 2.0, -0.5, 1.2]) * s,
                              pma=np.array([0.5 * s, -0.2]), hga=np.array([0.3, 0.4 * s])))
    return out


@pytest.fixture(scope="module")
def terrain():
    u = np.linspace(0.0, 8.0, 81)
    return Terrain.from_array(0.05 * np.sin(u)[:, None] + 0.1 * np.cos(u)[None, :], 0.1, origin=(-3.0, -3.0),
                              name="wavy")


@pytest.fixture(scope="module")
def written(tmp_path_factory, terrain):
    quick, deep = states(), states(N + 7, offset=0.05)
    commands = parse_source(SEQUENCE).commands
    epoch = parse_epoch("sol=3", "opportunity")
    channels, messages = scene3d.scene_messages({"quick": quick, "deep": deep}, terrain, commands=commands,
                                                epoch_ns=epoch, primary="quick")
    alerts = [Alert(Severity.WARNING, Code.TILT_LIMIT, commands[1].line, 1, "tilt", t=40.0)]
    path = tmp_path_factory.mktemp("scene") / "telemetry.mcap"
    write_mcap(path, quick, alerts, sequence_name="s.seq", mode="both", extra_timelines={"deep": deep},
               epoch_ns=epoch, command_text={c.index: c.to_text() for c in commands}, channels=channels,
               messages=messages)
    return read_mcap(path), quick, deep, commands, epoch


def test_scene_channels_use_foxglove_schema_names(written):
    tel = written[0]
    for topic in (scene3d.TERRAIN_TOPIC, scene3d.ROVER_TOPIC, scene3d.TARGETS_TOPIC):
        assert tel.schemas[topic][0] == "foxglove.SceneUpdate" == tel.schemas[topic][2]["title"]
        assert len(tel[topic]) == 1
        for e in tel[topic][0]["entities"]:
            assert set(e) == set(scene3d.SCENE_ENTITY_SCHEMA["required"])
    for topic in (scene3d.BODIES_TOPIC, "/deep" + scene3d.BODIES_TOPIC):
        assert tel.schemas[topic][0] == "foxglove.FrameTransforms"


def test_terrain_triangle_list_is_the_height_map(written, terrain):
    (e,) = written[0][scene3d.TERRAIN_TOPIC][0]["entities"]
    assert e["id"] == "terrain" and e["frame_id"] == "world"
    (tri,) = e["triangles"]
    pts = np.array([[p["x"], p["y"], p["z"]] for p in tri["points"]])
    idx = np.array(tri["indices"]).reshape(-1, 3)
    assert len(pts) == 81 * 81 and len(idx) == 2 * 80 * 80  # 81 samples a side: drawn whole
    # world = (north, west, up): every vertex is a terrain sample at its elevation (mm rounding)
    np.testing.assert_allclose(pts[:, 2], terrain.elevation_at(pts[:, 0], -pts[:, 1]), atol=6e-4)
    a, b, c = pts[idx[:, 0]], pts[idx[:, 1]], pts[idx[:, 2]]
    up = np.cross(b - a, c - a)[:, 2]
    assert np.all(up > 0)  # counter-clockwise seen from above
    assert np.isclose(np.abs(up).sum() / 2, 8.0 * 8.0, rtol=1e-9)  # the triangles tile the 8 m x 8 m map
    # vertex colours tint the relief: the lowest vertex darkest, the highest lightest
    colors = np.array([[c["r"], c["g"], c["b"]] for c in tri["colors"]])
    assert len(colors) == len(pts)
    np.testing.assert_allclose(colors[np.argmin(pts[:, 2])], scene3d.TERRAIN_LOW_COLOR[:3])
    np.testing.assert_allclose(colors[np.argmax(pts[:, 2])], scene3d.TERRAIN_HIGH_COLOR[:3])


def test_terrain_is_decimated_to_the_limit():
    big = Terrain.from_array(np.zeros((1001, 601)), 0.02)
    vertices, tris, step = scene3d.terrain_triangles(big)
    assert step == 4
    assert len(vertices) == 251 * 151 and len(tris) == 2 * 250 * 150
    assert vertices[:, 0].max() == pytest.approx(20.0) and vertices[:, 1].min() == pytest.approx(-12.0)


def test_rover_entities_per_body_and_timeline(written):
    m = rover_model()
    ents = {e["id"]: e for e in written[0][scene3d.ROVER_TOPIC][0]["entities"]}
    bodies = [m.body(b).name for b in scene3d.rover_bodies(m)]
    drawn = [b for b in scene3d.rover_bodies(m)
             if any(m.geom_bodyid[g] == b and m.geom_group[g] == 2 for g in range(m.ngeom))]
    assert len(drawn) >= 20
    for timeline, alpha in (("quick", None), ("deep", scene3d.DEEP_ALPHA)):
        for b in drawn:
            e = ents[f"{timeline}/{m.body(b).name}"]
            assert e["frame_id"] == f"{timeline}/{m.body(b).name}" and e["frame_locked"]
            geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] == b and m.geom_group[g] == 2]
            n_caps = sum(m.geom_type[g] == 3 for g in geoms)
            assert len(e["cylinders"]) == sum(m.geom_type[g] in (3, 5) for g in geoms)
            assert len(e["spheres"]) == sum(m.geom_type[g] in (2, 4) for g in geoms) + 2 * n_caps
            assert len(e["cubes"]) == sum(m.geom_type[g] == 6 for g in geoms)
            assert len(e["triangles"]) == sum(m.geom_type[g] == 7 for g in geoms)
            if alpha is not None:
                assert all(p["color"]["a"] == alpha
                           for kind in ("cubes", "spheres", "cylinders", "triangles") for p in e[kind])
    assert {"quick/wheel_lf", "quick/idd_turret", "quick/pma_head", "deep/rover"} <= set(ents)
    assert "rover" in bodies


def body_points(tri: dict) -> np.ndarray:
    """A triangle list's points in its entity's (body) frame, through the primitive's pose."""
    q, t = tri["pose"]["orientation"], tri["pose"]["position"]
    R = quat_mat((q["w"], q["x"], q["y"], q["z"]))
    pts = np.array([[p["x"], p["y"], p["z"]] for p in tri["points"]])
    return pts @ R.T + np.array([t["x"], t["y"], t["z"]])


def test_mesh_geoms_are_drawn_where_mujoco_draws_them(written):
    """The wheel and solar-array meshes as triangle lists: through their pose, the wheel's
    points span the 0.13 m radius and 0.16 m width about the wheel axis, the array's its
    2.3 m span at the deck's height; every face is there, the indices in range."""
    m = rover_model()
    ents = {e["id"]: e for e in written[0][scene3d.ROVER_TOPIC][0]["entities"]}
    (wheel,) = ents["quick/wheel_lf"]["triangles"]
    p = body_points(wheel)  # the wheel body's frame: axis y, centre at the origin
    assert np.hypot(p[:, 0], p[:, 2]).max() == pytest.approx(0.13, abs=2e-4)
    assert p[:, 1].max() == pytest.approx(0.08, abs=2e-4) and p[:, 1].min() == pytest.approx(-0.08, abs=2e-4)
    g = next(g for g in range(m.ngeom) if m.geom_type[g] == 7 and m.body(m.geom_bodyid[g]).name == "wheel_lf")
    mesh = int(m.geom_dataid[g])
    assert len(wheel["indices"]) == 3 * m.mesh_facenum[mesh] and len(wheel["points"]) == m.mesh_vertnum[mesh]
    assert 0 <= min(wheel["indices"]) and max(wheel["indices"]) < len(wheel["points"])
    array = [body_points(t) for t in ents["quick/rover"]["triangles"]]
    assert len(array) == 2  # the panels and their cells
    panels = max(array, key=lambda a: np.ptp(a[:, 2]))
    assert np.ptp(panels[:, 1]) == pytest.approx(2.288, abs=1e-3)
    assert panels[:, 2].min() == pytest.approx(0.17, abs=2e-4) and panels[:, 2].max() == pytest.approx(0.19, abs=2e-4)


def test_rover_scene_stays_small(written):
    """Both timelines' rover entities, meshes and all, in well under a megabyte of JSON
    (each vertex to 0.1 mm; the MCAP compresses it further)."""
    tel = written[0]
    size = len(json.dumps(tel[scene3d.ROVER_TOPIC][0], separators=(",", ":")))
    assert size < 1_000_000, size


def compose(transforms: dict, frame: str):
    """World pose (R, t) of a frame by chaining the published parent -> child transforms."""
    R, t = np.eye(3), np.zeros(3)
    chain = []
    while frame != "world":
        tf = transforms[frame]
        chain.append(tf)
        frame = tf["parent_frame_id"]
    for tf in reversed(chain):
        q = tf["rotation"]
        Rq = quat_mat((q["w"], q["x"], q["y"], q["z"]))
        tr = tf["translation"]
        t = t + R @ np.array([tr["x"], tr["y"], tr["z"]])
        R = R @ Rq
    return R, t


@pytest.mark.parametrize("timeline", ["quick", "deep"])
def test_body_transforms_at_every_sample_put_the_tool_where_fsw_fk_does(written, timeline):
    tel, quick, deep, _, epoch = written
    samples = quick if timeline == "quick" else deep
    topic = scene3d.BODIES_TOPIC if timeline == "quick" else "/deep" + scene3d.BODIES_TOPIC
    msgs = [m for m in tel.messages if m.topic == topic]
    assert len(msgs) == len(samples)
    m = rover_model()
    names = {f"{timeline}/{m.body(b).name}" for b in scene3d.rover_bodies(m)}
    site = m.site(C.TOOL_SITES["MI"])
    for msg, s in zip(msgs, samples):
        assert msg.log_time == epoch + round(s.t * 1e9)
        tfs = {tf["child_frame_id"]: tf for tf in msg.data["transforms"]}
        assert set(tfs) == names  # every body, at every sample
        assert tfs[f"{timeline}/rover"]["parent_frame_id"] == "world"
        # the root: MuJoCo world = site frame flipped about x
        R_root, t_root = compose(tfs, f"{timeline}/rover")
        np.testing.assert_allclose(t_root, s.pose.position * [1, -1, -1], atol=1e-8)
        # the MI tool point, chained through the arm's body frames, in the MER rover frame
        R_t, t_t = compose(tfs, f"{timeline}/{m.body(int(site.bodyid[0])).name}")
        p_world = t_t + R_t @ site.pos
        p_rover = (R_root.T @ (p_world - t_root)) * [1, -1, -1]
        np.testing.assert_allclose(p_rover, idd.fk(s.idd, "MI").position, atol=1e-6)


def test_targets_in_the_site_frame(written, terrain):
    _, quick, _, commands, _ = written
    ents = {e["id"]: e for e in written[0][scene3d.TARGETS_TOPIC][0]["entities"]}
    wp = ents["waypoint/0"]
    assert wp["frame_id"] == "site"
    (disc,) = wp["cylinders"]
    p = disc["pose"]["position"]
    assert (p["x"], p["y"]) == (2.0, 1.0) and p["z"] == pytest.approx(-terrain.elevation_at(2.0, 1.0))
    assert disc["size"]["x"] == pytest.approx(0.6)  # 2 x tolerance
    assert f"line {commands[0].line}" in wp["texts"][0]["text"]
    # the rover-frame IDD target placed with the rover's pose at its command's start
    (sphere,) = ents["idd_target/1"]["spheres"]
    start = next(s for s in quick if s.command_index >= 1).pose
    from rehearsal.model.frames import rotation_from_euler

    expected = start.position + rotation_from_euler(start.heading, start.pitch, start.roll) @ [0.9, 0.1, 0.2]
    got = sphere["pose"]["position"]
    np.testing.assert_allclose([got["x"], got["y"], got["z"]], expected, atol=1e-12)


def test_epoch_and_alert_line(written):
    tel, quick, _, commands, epoch = written
    # sol 3 of Opportunity: landing 2004-01-25T05:05Z plus two sols of 88775.244 s
    assert epoch == 1_075_007_100 * 10**9 + 2 * 88_775_244 * 10**6
    assert min(m.log_time for m in tel.messages) == epoch
    assert tel.metadata["rehearsal"]["epoch_ns"] == str(epoch)
    (log,) = tel["/rehearsal/alerts"]
    assert commands[1].to_text() in log["message"] and log["line"] == commands[1].line


def test_rehearsed_qpos_is_what_the_video_poses():
    import mujoco

    from rehearsal.outputs.video import pose_model

    m = rover_model()
    d = mujoco.MjData(m)
    sample = states(5)
    qpos = scene3d.rehearsed_qpos(m, sample)
    for q, s in zip(qpos, sample):
        pose_model(m, d, s)
        np.testing.assert_array_equal(q, d.qpos)


@pytest.mark.parametrize("name", ["bundled", 'odd "name" @@points@@'])
def test_terrain_message_formatted_directly_reads_as_the_entity(name):
    """terrain_update (arrays formatted in one go) parses to the same message as the entity
    built as dicts and dumped by json, whatever the terrain's name."""
    import json

    rng = np.random.default_rng(2)
    t = Terrain.from_array(rng.normal(0.0, 0.05, (300, 200)), 0.04, (-3.0, 1.0), name=name)
    fast = json.loads(scene3d.terrain_update(t, 123_456_789))
    slow = json.loads(scene3d._scene_update([scene3d.terrain_entity(t, 123_456_789)]))
    (a,), (b,) = fast["entities"], slow["entities"]
    assert fast["deletions"] == slow["deletions"] == []
    assert {k: v for k, v in a.items() if k != "triangles"} == {k: v for k, v in b.items() if k != "triangles"}
    (ta,), (tb,) = a["triangles"], b["triangles"]
    assert ta.keys() == tb.keys() and ta["indices"] == tb["indices"] and ta["pose"] == tb["pose"]
    for key in ("points", "colors"):
        assert [list(p) for p in ta[key]] == [list(p) for p in tb[key]]  # same fields, same order
        np.testing.assert_array_equal([list(p.values()) for p in ta[key]], [list(p.values()) for p in tb[key]])
    assert a["metadata"][0]["value"] == name


def _terrain_update_one_format(t, ns):
    """terrain_update as it was written before each distinct number was formatted once: every
    vertex, colour and index through one ``%`` (the reference for the bytes)."""
    vertices, tris, step = scene3d.terrain_triangles(t)
    e = scene3d.entity(ns, scene3d.WORLD_FRAME, "terrain", triangles=[{
        "pose": scene3d._pose_dict(), "points": "@@points@@", "color": scene3d._rgba(scene3d.TERRAIN_COLOR),
        "colors": "@@colors@@", "indices": "@@indices@@"}])
    e["frame_locked"] = False
    e["metadata"] = [{"key": "source", "value": str(t.name)},
                     {"key": "drawn_cell_m", "value": f"{t.resolution * step:g}"},
                     {"key": "triangles", "value": str(len(tris))}]
    text = scene3d._scene_update([e]).decode()
    v = np.round(vertices, 3) + 0.0
    c = scene3d.terrain_colors(vertices[:, 2]) + 0.0
    points = "[" + ",".join(['{"x":%.3f,"y":%.3f,"z":%.3f}'] * len(v)) % tuple(v.ravel().tolist()) + "]"
    colors = "[" + ",".join(['{"r":%.2f,"g":%.2f,"b":%.2f,"a":%.2f}'] * len(c)) % tuple(c.ravel().tolist()) + "]"
    flat = tris.ravel().tolist()
    indices = "[" + ",".join(["%d"] * len(flat)) % tuple(flat) + "]"
    for key, value in (("points", points), ("colors", colors), ("indices", indices)):
        text = text.replace(f'"@@{key}@@"', value, 1)
    return text.encode()


@pytest.mark.parametrize("case", ["bundled", "decimated", "noise", "flat", "tiny_near_zero", "odd_name"])
def test_terrain_message_bytes_equal_one_format_per_number(case):
    """Formatting each distinct number once gives the very bytes of formatting every number:
    rows' x, columns' y, elevations with signs and -0.0 rounding, colour ramps, indices."""
    rng = np.random.default_rng(5)
    t = {"bundled": lambda: Terrain.load(default_terrain()),
         "decimated": lambda: Terrain.from_array(rng.normal(0.0, 0.3, (700, 300)), 0.02, (-7.0, -2.5)),
         "noise": lambda: Terrain.from_array(rng.normal(0.0, 0.05, (300, 200)), 0.04, (-3.0, 1.0)),
         "flat": lambda: Terrain.from_array(np.full((9, 6), -0.25), 0.1, (0.0, 0.0)),
         "tiny_near_zero": lambda: Terrain.from_array(rng.normal(0.0, 4e-4, (40, 60)), 0.3, (-0.0004, 0.0)),
         "odd_name": lambda: Terrain.from_array(rng.normal(0.0, 0.1, (30, 50)), 0.05, name='odd "name" @@points@@'),
         }[case]()
    assert scene3d.terrain_update(t, 987_654_321) == _terrain_update_one_format(t, 987_654_321)


def _body_transforms_one_format(m, sample, times_ns, timeline):
    """body_transforms as it was written before each distinct number was formatted once:
    every message's numbers through one ``%`` of _TF_BODY's ``%.9g`` (the reference bytes)."""
    import mujoco

    d = mujoco.MjData(m)
    bodies = np.array(scene3d.rover_bodies(m))
    parents = np.array([int(m.body_parentid[b]) for b in bodies])
    name = lambda b: json.dumps(scene3d.WORLD_FRAME if b == 0 else f"{timeline}/{mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b)}")
    n = len(sample)
    xpos, xquat, xmat = np.empty((n, m.nbody, 3)), np.empty((n, m.nbody, 4)), np.empty((n, m.nbody, 3, 3))
    for k, q in enumerate(scene3d.rehearsed_qpos(m, sample)):
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        xpos[k], xquat[k], xmat[k] = d.xpos, d.xquat, d.xmat.reshape(-1, 3, 3)
    t_rel = np.einsum("knji,knj->kni", xmat[:, parents], xpos[:, bodies] - xpos[:, parents])
    q_rel = scene3d._quat_conj_mul(xquat[:, parents], xquat[:, bodies])[..., [1, 2, 3, 0]]
    heads = [(scene3d._TF_HEAD % (name(p), name(b))).replace("%", "%%") for b, p in zip(bodies, parents)]
    template = '{"transforms":[' + ",".join('{"timestamp":{"sec":%d,"nsec":%d},' + h + scene3d._TF_BODY
                                            for h in heads) + "]}"
    stamps = np.array([divmod(int(ns), 1_000_000_000) for ns in times_ns], float).reshape(n, 1, 2)
    values = np.concatenate([np.broadcast_to(stamps, (n, len(bodies), 2)), t_rel, q_rel], axis=-1).reshape(n, -1)
    return [(int(ns), (template % tuple(row)).encode()) for ns, row in zip(times_ns, values.tolist())]


@pytest.mark.parametrize("arm", ["moving", "stowed"])
def test_body_transforms_are_one_format_per_message(arm):
    """Formatting each distinct number once, and a body whose joints hold still once for the
    timeline, gives the messages of formatting every message's numbers (the arm moving and at
    rest, the suspension working, times on a mission epoch): the same frames and stamps in the
    same order; a moving body's numbers the very same text; a still one's the first sample's,
    within rounding (1e-12) of each sample's own."""
    m = rover_model("opportunity")
    sample = states(60)
    for k, s in enumerate(sample):
        if arm == "stowed":  # the arm still throughout: its links go into the template
            sample[k] = s.evolve(idd=np.array([0.3, -0.4, 2.0, -0.5, 1.2]))
        elif k >= 30:  # the arm moves through the second half
            sample[k] = s.evolve(idd=np.asarray(s.idd, float) + 0.01 * (k - 30))
    times = [1_077_278_400_000_000_000 + int(s.t * 1e9) for s in sample]
    got = scene3d.body_transforms(m, sample, times, "quick")
    want = _body_transforms_one_format(m, sample, times, "quick")
    assert [t for t, _ in got] == [t for t, _ in want]
    import mujoco

    bodies = scene3d.rover_bodies(m)
    moving = scene3d._moving_bodies(m, bodies, scene3d.rehearsed_qpos(m, sample))
    names = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b): bool(v) for b, v in zip(bodies, moving)}
    assert names["rover"] and names["rocker_left"] and names["bogie_right"]
    assert not any(v for k, v in names.items() if k.startswith("wheel_")) and not names["idd_base"]  # unspun; fixed
    assert names["idd_link3"] == (arm == "moving")
    first = json.loads(got[0][1])["transforms"]
    for (_, g), (_, w) in zip(got, want):
        g, w = json.loads(g)["transforms"], json.loads(w)["transforms"]
        assert [(a["parent_frame_id"], a["child_frame_id"], a["timestamp"]) for a in g] == \
               [(a["parent_frame_id"], a["child_frame_id"], a["timestamp"]) for a in w]
        for a, b, f, moves in zip(g, w, first, moving):
            for part in ("translation", "rotation"):
                if moves:
                    assert a[part] == b[part]
                else:
                    assert a[part] == f[part]
                    np.testing.assert_allclose(list(a[part].values()), list(b[part].values()), rtol=0, atol=1e-12)