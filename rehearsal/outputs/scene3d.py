"""The 3D scene of a rehearsal for Foxglove's 3D panel: the terrain, the rover's bodies
and the sequence's targets as ``foxglove.SceneUpdate`` entities, and every rover body's
pose at every sample as ``foxglove.FrameTransforms``.

Channels (JSON, Foxglove's well-known JSON schemas field for field)::

    /scene/terrain     foxglove.SceneUpdate      once: entity "terrain", a triangle list in "world"
    /scene/rover       foxglove.SceneUpdate      once: one entity per rover body and timeline,
                                                 frame_locked to that body's frame
    /scene/targets     foxglove.SceneUpdate      once: GOTO_WAYPOINT discs (radius = tolerance)
                                                 and IDD_PLACE targets (sphere + normal arrow) in "site"
    /rover/bodies      foxglove.FrameTransforms  every sample: each body in its parent body
    /NAME/rover/bodies                           the same for another timeline (``--mode both``: /deep/...)

Frames. Each timeline has its own tree, ``TIMELINE/BODY`` (``quick/rover``,
``quick/rocker_left`` ..., ``deep/rover`` ...): the MuJoCo body ``rover`` is the child of
``world`` (the MuJoCo world, z up, see :mod:`rehearsal.outputs.telemetry`), every other body
the child of its parent body. The poses come from MuJoCo's forward kinematics
(``mj_kinematics``) of the compiled MER model with the rehearsed ``qpos``: the root from
the rover pose, the joints from the rehearsed rocker, bogie, steering, IDD, PMA and HGA
angles (wheel spin is not rehearsed and stays 0).

Rover entities. Every visual geom (group 2) of a body becomes a primitive in that body's
frame: box -> cube, sphere -> sphere, ellipsoid -> scaled sphere, cylinder -> cylinder
(both have their axis on z), capsule -> a cylinder and two end spheres, mesh -> an indexed
triangle list of MuJoCo's vertices and faces (:func:`mesh_triangles`). The deep-sim
rover in ``--mode both`` is drawn translucent (alpha :data:`DEEP_ALPHA`).

Terrain. The height map's samples, tinted by elevation (dark low, light high), every ``k``-th row and column (the last ones always
kept) with ``k = ceil(max(rows, cols) / TERRAIN_MAX_SIDE)``, as vertices at their exact
elevations, two triangles per cell, counter-clockwise seen from above: at most
``TERRAIN_MAX_SIDE**2`` vertices and ``2 (TERRAIN_MAX_SIDE - 1)**2`` triangles (129,032),
a few MB of JSON (zstd-compressed in the file). The bundled example (481 x 481
samples at 5 cm, 24 m a side) is drawn at 10 cm: 241 x 241 vertices, 115,200 triangles.
"""
from __future__ import annotations

import json
import math
from typing import Iterable, Sequence

import mujoco
import numpy as np

from rehearsal.model import constants as C
from rehearsal.model.frames import mj_poses_from_site, rotation_from_euler
from rehearsal.model.mjcf import rover_model
from rehearsal.outputs.telemetry import (
    JOINT_NAMES, SITE_FRAME, WORLD_FRAME, _joint_table, _quaternion_schema, _stamp, _time_schema, _vector3_schema,
    time_ns,
)

TERRAIN_TOPIC = "/scene/terrain"
ROVER_TOPIC = "/scene/rover"
TARGETS_TOPIC = "/scene/targets"
BODIES_TOPIC = "/rover/bodies"

#: Largest terrain side drawn, in vertices (see the module docstring).
TERRAIN_MAX_SIDE = 256
TERRAIN_COLOR = (0.72, 0.48, 0.32, 1.0)  # regolith, as the MuJoCo scene draws it
#: Vertex colours run from LOW at the map's lowest sample to HIGH at its highest, so that
#: relief reads at a glance whatever the panel's lighting.
TERRAIN_LOW_COLOR = (0.42, 0.26, 0.17, 1.0)
TERRAIN_HIGH_COLOR = (0.90, 0.70, 0.52, 1.0)
WAYPOINT_COLOR = (0.1, 0.8, 0.3, 0.5)
IDD_TARGET_COLOR = (0.95, 0.3, 0.1, 0.9)
DEEP_ALPHA = 0.55
VISUAL_GROUP = 2
#: Decimals of a mesh vertex in metres: 0.1 mm, below anything the panel draws, and a
#: compact message (the rover's meshes draw about 4,300 vertices in all).
MESH_DECIMALS = 4


# --- Foxglove's JSON schemas (foxglove-sdk schemas/jsonschema), field for field ---------

def _color_schema(description: str) -> dict:
    return {"title": "foxglove.Color", "description": description, "type": "object",
            "properties": {c: {"type": "number", "minimum": 0, "maximum": 1, "description": f"{name} value between 0 and 1"}
                           for c, name in zip("rgba", ("Red", "Green", "Blue", "Alpha"))},
            "required": list("rgba")}


def _point3_schema(description: str) -> dict:
    return {"title": "foxglove.Point3", "description": description, "type": "object",
            "properties": {a: {"type": "number", "description": f"{a} coordinate position"} for a in "xyz"},
            "required": list("xyz")}


def _pose(description: str) -> dict:
    return {"title": "foxglove.Pose", "description": description, "type": "object",
            "properties": {"position": _vector3_schema("Point denoting position in 3D space"),
                           "orientation": _quaternion_schema("Quaternion denoting orientation in 3D space")},
            "required": ["position", "orientation"]}


def _primitive(title: str, description: str, fields: dict) -> dict:
    return {"title": title, "description": description, "type": "object", "properties": fields,
            "required": list(fields)}


_NUM = {"type": "number"}
_COLOR = _color_schema("Color of the primitive")
_CUBE = _primitive("foxglove.CubePrimitive", "A primitive representing a cube or rectangular prism", {
    "pose": _pose("Position of the center of the cube and orientation of the cube"),
    "size": _vector3_schema("Size of the cube along each axis"), "color": _COLOR})
_SPHERE = _primitive("foxglove.SpherePrimitive", "A primitive representing a sphere or ellipsoid", {
    "pose": _pose("Position of the center of the sphere and orientation of the sphere"),
    "size": _vector3_schema("Size (diameter) of the sphere along each axis"), "color": _COLOR})
_CYLINDER = _primitive("foxglove.CylinderPrimitive", "A primitive representing a cylinder, elliptic cylinder, or truncated cone", {
    "pose": _pose("Position of the center of the cylinder and orientation of the cylinder. The flat face(s) are perpendicular to the z-axis."),
    "size": _vector3_schema("Size of the cylinder's bounding box"),
    "bottom_scale": {"type": "number", "description": "0-1, ratio of the diameter of the cylinder's bottom face (min z) to the bottom of the bounding box"},
    "top_scale": {"type": "number", "description": "0-1, ratio of the diameter of the cylinder's top face (max z) to the top of the bounding box"},
    "color": _COLOR})
_ARROW = _primitive("foxglove.ArrowPrimitive", "A primitive representing an arrow", {
    "pose": _pose("Position of the arrow's tail and orientation of the arrow. Identity orientation means the arrow points in the +x direction."),
    "shaft_length": {"type": "number", "description": "Length of the arrow shaft"},
    "shaft_diameter": {"type": "number", "description": "Diameter of the arrow shaft"},
    "head_length": {"type": "number", "description": "Length of the arrow head"},
    "head_diameter": {"type": "number", "description": "Diameter of the arrow head"},
    "color": _color_schema("Color of the arrow")})
_LINE = _primitive("foxglove.LinePrimitive", "A primitive representing a series of points connected by lines", {
    "type": {"title": "foxglove.LineType", "description": "An enumeration indicating how input points should be interpreted to create lines",
             "oneOf": [{"title": n, "const": v, "description": d} for n, v, d in
                       (("LINE_STRIP", 0, "Connected line segments: 0-1, 1-2, ..., (n-1)-n"),
                        ("LINE_LOOP", 1, "Closed polygon: 0-1, 1-2, ..., (n-1)-n, n-0"),
                        ("LINE_LIST", 2, "Individual line segments: 0-1, 2-3, 4-5, ..."))]},
    "pose": _pose("Origin of lines relative to reference frame"),
    "thickness": {"type": "number", "minimum": 0, "description": "Line thickness"},
    "scale_invariant": {"type": "boolean", "description": "Indicates whether `thickness` is a fixed size in screen pixels (true), or specified in world coordinates and scales with distance from the camera (false)"},
    "points": {"type": "array", "items": _point3_schema("Points along the line"), "description": "Points along the line"},
    "color": _color_schema("Solid color to use for the whole line. One of `color` or `colors` must be provided."),
    "colors": {"type": "array", "items": _color_schema("Per-point colors"), "description": "Per-point colors (if specified, must have the same length as `points`). One of `color` or `colors` must be provided."},
    "indices": {"type": "array", "items": {"type": "integer", "minimum": 0}, "description": "Indices into the `points` and `colors` attribute arrays, which can be used to avoid duplicating attribute data."}})
_TRIANGLES = _primitive("foxglove.TriangleListPrimitive", "A primitive representing a set of triangles or a surface tiled by triangles", {
    "pose": _pose("Origin of triangles relative to reference frame"),
    "points": {"type": "array", "items": _point3_schema("Vertices to use for triangles, interpreted as a list of triples (0-1-2, 3-4-5, ...)"), "description": "Vertices to use for triangles, interpreted as a list of triples (0-1-2, 3-4-5, ...)"},
    "color": _color_schema("Solid color to use for the whole shape. One of `color` or `colors` must be provided."),
    "colors": {"type": "array", "items": _color_schema("Per-vertex colors"), "description": "Per-vertex colors (if specified, must have the same length as `points`). One of `color` or `colors` must be provided."},
    "indices": {"type": "array", "items": {"type": "integer", "minimum": 0}, "description": "Indices into the `points` and `colors` attribute arrays, which can be used to avoid duplicating attribute data."}})
_TEXT = _primitive("foxglove.TextPrimitive", "A primitive representing a text label", {
    "pose": _pose("Position of the center of the text box and orientation of the text. Identity orientation means the text is oriented in the xy-plane and flows from -x to +x."),
    "billboard": {"type": "boolean", "description": "Whether the text should respect `pose.orientation` (false) or always face the camera (true)"},
    "font_size": {"type": "number", "description": "Font size (height of one line of text)"},
    "scale_invariant": {"type": "boolean", "description": "Indicates whether `font_size` is a fixed size in screen pixels (true), or specified in world coordinates and scales with distance from the camera (false)"},
    "color": _color_schema("Color of the text"), "text": {"type": "string", "description": "Text"}})
_MODEL = _primitive("foxglove.ModelPrimitive", "A primitive representing a 3D model file loaded from an external URL or embedded data", {
    "pose": _pose("Origin of model relative to reference frame"),
    "scale": _vector3_schema("Scale factor to apply to the model along each axis"),
    "color": _color_schema("Solid color to use for the whole model if `override_color` is true."),
    "override_color": {"type": "boolean", "description": "Whether to use the color specified in `color` instead of any materials embedded in the original model."},
    "url": {"type": "string", "description": "URL pointing to model file. One of `url` or `data` should be provided."},
    "media_type": {"type": "string", "description": "[Media type](https://developer.mozilla.org/en-US/docs/Web/HTTP/Basics_of_HTTP/MIME_types) of embedded model (e.g. `model/gltf-binary`). Required if `data` is provided instead of `url`. Overrides the inferred media type if `url` is provided."},
    "data": {"type": "string", "contentEncoding": "base64", "description": "Embedded model. One of `url` or `data` should be provided. If `data` is provided, `media_type` must be set to indicate the type of the data."}})


def _array(items: dict, description: str) -> dict:
    return {"type": "array", "items": items, "description": description}


SCENE_ENTITY_SCHEMA = _primitive("foxglove.SceneEntity", "A visual element in a 3D scene. An entity may be composed of multiple primitives which all share the same frame of reference.", {
    "timestamp": _time_schema("Timestamp of the entity"),
    "frame_id": {"type": "string", "description": "Frame of reference"},
    "id": {"type": "string", "description": "Identifier for the entity. A entity will replace any prior entity on the same topic with the same `id`."},
    "lifetime": {"type": "object", "title": "duration", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}},
                 "description": "Length of time (relative to `timestamp`) after which the entity should be automatically removed. Zero value indicates the entity should remain visible until it is replaced or deleted."},
    "frame_locked": {"type": "boolean", "description": "Whether the entity should keep its location in the fixed frame (false) or follow the frame specified in `frame_id` as it moves relative to the fixed frame (true)"},
    "metadata": _array({"title": "foxglove.KeyValuePair", "description": "Additional user-provided metadata associated with the entity. Keys must be unique.", "type": "object",
                        "properties": {"key": {"type": "string", "description": "Key"}, "value": {"type": "string", "description": "Value"}},
                        "required": ["key", "value"]}, "Additional user-provided metadata associated with the entity. Keys must be unique."),
    "arrows": _array(_ARROW, "Arrow primitives"), "cubes": _array(_CUBE, "Cube primitives"),
    "spheres": _array(_SPHERE, "Sphere primitives"), "cylinders": _array(_CYLINDER, "Cylinder primitives"),
    "lines": _array(_LINE, "Line primitives"), "triangles": _array(_TRIANGLES, "Triangle list primitives"),
    "texts": _array(_TEXT, "Text primitives"), "models": _array(_MODEL, "Model primitives")})

SCENE_UPDATE_SCHEMA = _primitive("foxglove.SceneUpdate", "An update to the entities displayed in a 3D scene", {
    "deletions": _array(_primitive("foxglove.SceneEntityDeletion", "Command to remove previously published entities", {
        "timestamp": _time_schema("Timestamp of the deletion. Only matching entities earlier than this timestamp will be deleted."),
        "type": {"title": "foxglove.SceneEntityDeletionType", "description": "Type of deletion action to perform",
                 "oneOf": [{"title": "MATCHING_ID", "const": 0, "description": "Delete the existing entity on the same topic that has the provided `id`"},
                           {"title": "ALL", "const": 1, "description": "Delete all existing entities on the same topic"}]},
        "id": {"type": "string", "description": "Identifier which must match if `type` is `MATCHING_ID`."}}),
        "Scene entities to delete"),
    "entities": _array(SCENE_ENTITY_SCHEMA, "Scene entities to add or replace")})

_TRANSFORM = _primitive("foxglove.FrameTransform", "A transform between two reference frames in 3D space", {
    "timestamp": _time_schema("Timestamp of transform"),
    "parent_frame_id": {"type": "string", "description": "Name of the parent frame"},
    "child_frame_id": {"type": "string", "description": "Name of the child frame"},
    "translation": _vector3_schema("Translation component of the transform"),
    "rotation": _quaternion_schema("Rotation component of the transform")})
FRAME_TRANSFORMS_SCHEMA = _primitive("foxglove.FrameTransforms", "An array of FrameTransform messages", {
    "transforms": _array(_TRANSFORM, "Array of transforms")})

SCENE_CHANNELS: dict[str, tuple[str, dict]] = {
    TERRAIN_TOPIC: ("foxglove.SceneUpdate", SCENE_UPDATE_SCHEMA),
    ROVER_TOPIC: ("foxglove.SceneUpdate", SCENE_UPDATE_SCHEMA),
    TARGETS_TOPIC: ("foxglove.SceneUpdate", SCENE_UPDATE_SCHEMA),
    BODIES_TOPIC: ("foxglove.FrameTransforms", FRAME_TRANSFORMS_SCHEMA),
}


# --- entities ---------------------------------------------------------------------------

def _xyz(v) -> dict:
    return {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}


def _quat(q_wxyz) -> dict:
    w, x, y, z = (float(c) for c in q_wxyz)
    return {"x": x, "y": y, "z": z, "w": w}


def _pose_dict(pos=(0.0, 0.0, 0.0), quat=(1.0, 0.0, 0.0, 0.0)) -> dict:
    return {"position": _xyz(pos), "orientation": _quat(quat)}


def _rgba(c) -> dict:
    return {"r": float(c[0]), "g": float(c[1]), "b": float(c[2]), "a": float(c[3])}


def entity(ns: int, frame_id: str, entity_id: str, **primitives) -> dict:
    """A SceneEntity with every field present (empty lists for unused primitives), shown
    until replaced (lifetime 0) and locked to its frame."""
    out = {"timestamp": _stamp(ns), "frame_id": frame_id, "id": entity_id, "lifetime": {"sec": 0, "nsec": 0},
           "frame_locked": True, "metadata": []}
    for kind in ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models"):
        out[kind] = primitives.pop(kind, [])
    if primitives:
        raise ValueError(f"unknown primitive kinds {sorted(primitives)}")
    return out


def _scene_update(entities: list[dict]) -> bytes:
    return json.dumps({"deletions": [], "entities": entities}, separators=(",", ":"), allow_nan=False).encode()


def terrain_triangles(terrain, max_side: int = TERRAIN_MAX_SIDE) -> tuple[np.ndarray, np.ndarray, int]:
    """(vertices (n, 3) in the MuJoCo world frame, triangle indices (m, 3), step k): the
    terrain's samples every k-th row and column (last ones kept), two counter-clockwise
    (seen from above, +z) triangles per cell."""
    n_i, n_j = terrain.shape
    step = max(1, math.ceil(max(n_i, n_j) / max_side))
    rows = np.unique(np.r_[np.arange(0, n_i, step), n_i - 1])
    cols = np.unique(np.r_[np.arange(0, n_j, step), n_j - 1])
    x, y = terrain.x[rows], terrain.y[cols]
    h = terrain.elevation[np.ix_(rows, cols)]
    X, Y = np.meshgrid(x, y, indexing="ij")
    vertices = np.stack([X, -Y, h], axis=-1).reshape(-1, 3)  # world: (north, west, up)
    a, b = len(rows), len(cols)
    idx = np.arange(a * b).reshape(a, b)
    v00, v10, v01, v11 = idx[:-1, :-1], idx[1:, :-1], idx[:-1, 1:], idx[1:, 1:]
    tris = np.concatenate([np.stack([v00, v01, v10], -1).reshape(-1, 3),
                           np.stack([v10, v01, v11], -1).reshape(-1, 3)])
    return vertices, tris, step


def terrain_colors(h: np.ndarray) -> np.ndarray:
    """(n, 4) RGBA per vertex: linear from TERRAIN_LOW_COLOR to TERRAIN_HIGH_COLOR over the
    elevation range (two decimals; a flat map is all LOW)."""
    span = float(h.max() - h.min()) if h.size else 0.0
    u = (h - h.min()) / span if span > 0 else np.zeros_like(h)
    low, high = np.asarray(TERRAIN_LOW_COLOR), np.asarray(TERRAIN_HIGH_COLOR)
    return np.round(low + u[:, None] * (high - low), 2)


def terrain_entity(terrain, ns: int) -> dict:
    vertices, tris, step = terrain_triangles(terrain)
    # millimetres are below anything the panel draws, and keep the message compact
    points = [{"x": x, "y": y, "z": z} for x, y, z in np.round(vertices, 3).tolist()]
    tri = {"pose": _pose_dict(), "points": points, "color": _rgba(TERRAIN_COLOR),
           "colors": [{"r": r, "g": g, "b": b, "a": a} for r, g, b, a in terrain_colors(vertices[:, 2]).tolist()],
           "indices": tris.ravel().tolist()}
    e = entity(ns, WORLD_FRAME, "terrain", triangles=[tri])
    e["frame_locked"] = False
    e["metadata"] = [{"key": "source", "value": str(terrain.name)},
                     {"key": "drawn_cell_m", "value": f"{terrain.resolution * step:g}"},
                     {"key": "triangles", "value": str(len(tris))}]
    return e


def terrain_update(terrain, ns: int) -> bytes:
    """The terrain's SceneUpdate message, as JSON bytes: what ``_scene_update([terrain_entity
    (terrain, ns)])`` gives, numbers alike (vertices in mm, colours in hundredths), with the
    vertex, colour and index arrays written as text directly instead of a dict per vertex.
    The arrays go in at placeholders that ``json.dumps`` cannot produce from any name (it
    escapes the quotes around them).

    Each distinct number is formatted once: a vertex's x is its row's and its y its
    column's, the elevations and colours (hundredths of a linear ramp) repeat, and an index
    is a vertex number; so the text is joined from a few thousand formatted values, not
    half a million (the same ``%.3f``, ``%.2f`` and ``%d`` of the same floats and integers,
    byte for byte: ``tests/outputs/test_scene3d.py``)."""
    vertices, tris, step = terrain_triangles(terrain)
    e = entity(ns, WORLD_FRAME, "terrain", triangles=[{"pose": _pose_dict(), "points": "@@points@@",
                                                        "color": _rgba(TERRAIN_COLOR), "colors": "@@colors@@",
                                                        "indices": "@@indices@@"}])
    e["frame_locked"] = False
    e["metadata"] = [{"key": "source", "value": str(terrain.name)},
                     {"key": "drawn_cell_m", "value": f"{terrain.resolution * step:g}"},
                     {"key": "triangles", "value": str(len(tris))}]
    text = _scene_update([e]).decode()
    n_rows, n_cols = _grid_shape(terrain)
    v = (np.round(vertices, 3) + 0.0).reshape(n_rows, n_cols, 3)  # + 0.0: no "-0.000"
    # vertex (i, j) is at (x of row i, -y of column j, its elevation)
    heads = _formatted('{"x":%.3f,"y":', v[:, 0, 0])[:, None] + _formatted('%.3f,"z":', v[0, :, 1])[None, :]
    points = "[" + ",".join((heads + _formatted('%.3f}', v[..., 2])).ravel().tolist()) + "]"
    c = terrain_colors(vertices[:, 2]) + 0.0
    colors = "[" + ",".join(_formatted_colors('{"r":%.2f,"g":%.2f,"b":%.2f,"a":%.2f}', c)) + "]"
    numbers = np.array([str(k) for k in range(len(vertices))], dtype=object)
    indices = "[" + ",".join(numbers[tris.ravel()].tolist()) + "]"
    for key, value in (("points", points), ("colors", colors), ("indices", indices)):
        text = text.replace(f'"@@{key}@@"', value, 1)
    return text.encode()


def _grid_shape(terrain, max_side: int = TERRAIN_MAX_SIDE) -> tuple[int, int]:
    """(rows, columns) of :func:`terrain_triangles`' vertex grid."""
    n_i, n_j = terrain.shape
    step = max(1, math.ceil(max(n_i, n_j) / max_side))
    return len(np.unique(np.r_[np.arange(0, n_i, step), n_i - 1])), len(np.unique(np.r_[np.arange(0, n_j, step), n_j - 1]))


def _formatted(template: str, values: np.ndarray) -> np.ndarray:
    """``template % value`` of every value (an object array of ``values``' shape), each
    distinct value formatted once."""
    distinct, where = np.unique(values, return_inverse=True)
    texts = np.array([template % u for u in distinct.tolist()], dtype=object)
    return texts[where.reshape(values.shape)]


def _formatted_colors(template: str, rgba: np.ndarray) -> list[str]:
    """``template % tuple(row)`` of every row of (n, 4) colours in hundredths in [0, 1], each
    distinct colour formatted once (from its first row; rows of one colour are equal)."""
    hundredths = np.rint(np.clip(rgba, 0.0, 1.0) * 100.0).astype(np.int64)
    code = ((hundredths[:, 0] * 101 + hundredths[:, 1]) * 101 + hundredths[:, 2]) * 101 + hundredths[:, 3]
    _, first, where = np.unique(code, return_index=True, return_inverse=True)
    texts = np.array([template % tuple(rgba[k].tolist()) for k in first.tolist()], dtype=object)
    return texts[where.ravel()].tolist()


def rover_bodies(m: mujoco.MjModel) -> list[int]:
    """The rover's bodies (the subtree of the body ``rover``), in id order: parents first."""
    root = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, C.ROVER_BODY)
    return [b for b in range(1, m.nbody) if m.body_rootid[b] == root]


def geom_primitives(m: mujoco.MjModel, g: int, alpha: float | None = None) -> dict[str, list]:
    """A visual geom as Foxglove primitives in its body's frame."""
    t = int(m.geom_type[g])
    size, pos, quat = m.geom_size[g], m.geom_pos[g], m.geom_quat[g]
    color = list(m.geom_rgba[g])
    if alpha is not None:
        color[3] = alpha
    pose, rgba = _pose_dict(pos, quat), _rgba(color)
    T = mujoco.mjtGeom
    if t == T.mjGEOM_BOX:
        return {"cubes": [{"pose": pose, "size": _xyz(2 * size), "color": rgba}]}
    if t == T.mjGEOM_SPHERE:
        return {"spheres": [{"pose": pose, "size": _xyz([2 * size[0]] * 3), "color": rgba}]}
    if t == T.mjGEOM_ELLIPSOID:
        return {"spheres": [{"pose": pose, "size": _xyz(2 * size), "color": rgba}]}
    cylinder = {"pose": pose, "size": _xyz([2 * size[0], 2 * size[0], 2 * size[1]]), "bottom_scale": 1.0,
                "top_scale": 1.0, "color": rgba}
    if t == T.mjGEOM_CYLINDER:
        return {"cylinders": [cylinder]}
    if t == T.mjGEOM_CAPSULE:
        R = np.empty(9)
        mujoco.mju_quat2Mat(R, quat)
        axis = R.reshape(3, 3)[:, 2] * size[1]
        ends = [{"pose": _pose_dict(pos + s * axis, quat), "size": _xyz([2 * size[0]] * 3), "color": rgba}
                for s in (-1.0, 1.0)]
        return {"cylinders": [cylinder], "spheres": ends}
    if t == T.mjGEOM_MESH:
        return {"triangles": [mesh_triangles(m, int(m.geom_dataid[g]), pose, rgba)]}
    raise ValueError(f"geom {g} of type {t} has no Foxglove primitive here")


def mesh_triangles(m: mujoco.MjModel, mesh: int, pose: dict, rgba: dict) -> dict:
    """A mesh as one indexed triangle list in its geom's frame: MuJoCo's vertices (in the
    mesh frame it re-centred on the mesh's centre of volume, which the geom's pose already
    accounts for) to :data:`MESH_DECIMALS`, its faces as indices."""
    v0, nv = int(m.mesh_vertadr[mesh]), int(m.mesh_vertnum[mesh])
    f0, nf = int(m.mesh_faceadr[mesh]), int(m.mesh_facenum[mesh])
    vertices = np.round(m.mesh_vert[v0:v0 + nv].astype(float), MESH_DECIMALS)
    return {"pose": pose, "points": [{"x": x, "y": y, "z": z} for x, y, z in vertices.tolist()], "color": rgba,
            "colors": [], "indices": m.mesh_face[f0:f0 + nf].ravel().tolist()}


def rover_entities(m: mujoco.MjModel, timeline: str, ns: int, alpha: float | None = None) -> list[dict]:
    """One entity per rover body with visual geoms, in the frame ``timeline/body``."""
    out = []
    for b in rover_bodies(m):
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b)
        prims: dict[str, list] = {}
        for g in range(m.ngeom):
            if m.geom_bodyid[g] == b and m.geom_group[g] == VISUAL_GROUP:
                for kind, items in geom_primitives(m, g, alpha).items():
                    prims.setdefault(kind, []).extend(items)
        if prims:
            out.append(entity(ns, f"{timeline}/{name}", f"{timeline}/{name}", **prims))
    return out


def target_entities(commands: Iterable, states: Sequence, terrain, ns: int) -> list[dict]:
    """GOTO_WAYPOINT discs (radius = tolerance, on the terrain) and IDD_PLACE targets
    (sphere at the target, arrow along the outward normal, standoff in the label), in
    the site frame (x north, y east, z down). A rover-frame target is placed with the
    rover's pose at its command's start."""
    out = []
    for cmd in commands:
        a = cmd.args
        if cmd.name == "GOTO_WAYPOINT":
            x, y, tol = float(a["x"]), float(a["y"]), float(a["tolerance"])
            z = -float(terrain.elevation_at(x, y)) if terrain is not None else 0.0
            disc = {"pose": _pose_dict((x, y, z)), "size": _xyz((2 * tol, 2 * tol, 0.01)), "bottom_scale": 1.0,
                    "top_scale": 1.0, "color": _rgba(WAYPOINT_COLOR)}
            label = _text((x, y, z - 0.3), f"line {cmd.line}: waypoint ({x:g}, {y:g}) +/- {tol:g} m")
            out.append(entity(ns, SITE_FRAME, f"waypoint/{cmd.index}", cylinders=[disc], texts=[label]))
        elif cmd.name == "IDD_PLACE":
            target, normal = np.asarray(a["target"], float), np.asarray(a["normal"], float)
            if a.get("frame", "site") == "rover":
                at = [s for s in states if s.command_index >= cmd.index] or list(states)[-1:]
                if not at:
                    continue
                p = at[0].pose
                R = rotation_from_euler(p.heading, p.pitch, p.roll)
                target, normal = np.asarray(p.position, float) + R @ target, R @ normal
            n = normal / (np.linalg.norm(normal) or 1.0)
            sphere = {"pose": _pose_dict(target), "size": _xyz((0.04, 0.04, 0.04)), "color": _rgba(IDD_TARGET_COLOR)}
            arrow = {"pose": _pose_dict(target, _quat_x_to(n)), "shaft_length": 0.15, "shaft_diameter": 0.01,
                     "head_length": 0.05, "head_diameter": 0.03, "color": _rgba(IDD_TARGET_COLOR)}
            label = _text(target - 0.25 * n, f"line {cmd.line}: {a['tool']} target, standoff {float(a['standoff']):g} m")
            out.append(entity(ns, SITE_FRAME, f"idd_target/{cmd.index}", spheres=[sphere], arrows=[arrow],
                              texts=[label]))
    return out


def _text(pos, text: str) -> dict:
    return {"pose": _pose_dict(pos), "billboard": True, "font_size": 14.0, "scale_invariant": True,
            "color": _rgba((1.0, 1.0, 1.0, 1.0)), "text": text}


def _quat_x_to(n) -> np.ndarray:
    """The (w, x, y, z) quaternion turning +x onto the unit vector n."""
    q = np.empty(4)
    x = np.array([1.0, 0.0, 0.0])
    c = float(np.dot(x, n))
    if c < -1.0 + 1e-12:
        return np.array([0.0, 0.0, 0.0, 1.0])  # 180 deg about z
    axis = np.cross(x, n)
    q[0], q[1:] = 1.0 + c, axis
    return q / np.linalg.norm(q)


# --- per-sample body transforms ------------------------------------------------------------

# 9 significant digits: nanometres and nano-radians, far below what the panel draws
_TF_HEAD = '"parent_frame_id":%s,"child_frame_id":%s,'
_NUMBER = "%.9g"
_TF_BODY = ('"translation":{"x":%s,"y":%s,"z":%s},"rotation":{"x":%s,"y":%s,"z":%s,"w":%s}}'
            % ((_NUMBER,) * 7))
#: _TF_BODY with its numbers given as text (each formatted with _NUMBER beforehand)
_TF_BODY_TEXT = _TF_BODY.replace(_NUMBER, "%s")
#: Where a message template holds its sample's stamp (a character JSON text never holds raw)
_STAMP_MARK = "\x00"


def _quat_conj_mul(p, q):
    """conj(p) * q for (..., 4) (w, x, y, z) arrays: the rotation of q seen in p's frame."""
    pw, px, py, pz = (-p[..., k] if k else p[..., 0] for k in range(4))
    qw, qx, qy, qz = (q[..., k] for k in range(4))
    return np.stack([pw * qw - px * qx - py * qy - pz * qz,
                     pw * qx + px * qw + py * qz - pz * qy,
                     pw * qy - px * qz + py * qw + pz * qx,
                     pw * qz + px * qy - py * qx + pz * qw], axis=-1)


def rehearsed_qpos(m: mujoco.MjModel, states: Sequence) -> np.ndarray:
    """(n, nq) qpos of the samples: what :func:`rehearsal.outputs.video.pose_model` sets,
    for all samples at once (joint addresses looked up once; wheel spin 0)."""
    qpos = np.tile(m.qpos0, (len(states), 1))
    root = int(m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, C.ROOT_JOINT)])
    if len(states):
        poses = [s.pose for s in states]
        qpos[:, root:root + 3], qpos[:, root + 3:root + 7] = mj_poses_from_site(
            np.array([p.position for p in poses], float), [p.heading for p in poses], [p.pitch for p in poses],
            [p.roll for p in poses])
    # the telemetry's joint table: rocker, bogie, steering, IDD, PMA, HGA, one gather each
    adr = [int(m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)]) for j in JOINT_NAMES]
    qpos[:, adr] = _joint_table(states)
    return qpos


def _moving_bodies(m: mujoco.MjModel, bodies, qpos: np.ndarray) -> np.ndarray:
    """Per body (ids ``bodies``): whether any of its own joints' coordinates changes over
    the samples' ``qpos`` (n, nq); a body with none moves with its parent, rigidly. (A
    body's joints are consecutive, and so are their coordinates: from its first joint's
    address to the next body's first.)"""
    changes = (qpos != qpos[:1]).any(axis=0)
    start = np.append(m.jnt_qposadr, m.nq)  # each joint's first coordinate, then the end
    moving = np.zeros(len(bodies), bool)
    for k, b in enumerate(bodies):
        j, nj = int(m.body_jntadr[b]), int(m.body_jntnum[b])
        moving[k] = nj > 0 and bool(changes[start[j]:start[j + nj]].any())
    return moving


def _format_all(values: list[float]) -> list[str]:
    """``[_NUMBER % v for v in values]`` (as _TF_BODY writes a number), made by one ``%``
    over all of them and a split: a third less time than one ``%`` each."""
    if not values:
        return []
    texts = ((_NUMBER + "\n") * len(values) % tuple(values)).split("\n")
    texts.pop()  # after the last newline
    return texts


def body_transforms(m: mujoco.MjModel, states: Sequence, times_ns: Sequence[int], timeline: str):
    """(time ns, JSON bytes) of one FrameTransforms message per sample: every rover body
    in its parent body (the root in ``world``), from ``mj_kinematics`` at the rehearsed
    qpos: ``t = R_p^T (x_c - x_p)``, ``q = conj(q_p) q_c`` (the world body is the identity)."""
    d = mujoco.MjData(m)
    bodies = np.array(rover_bodies(m))
    parents = np.array([int(m.body_parentid[b]) for b in bodies])
    name = lambda b: json.dumps(WORLD_FRAME if b == 0 else f"{timeline}/{mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b)}")
    frames = [(name(p), name(b)) for b, p in zip(bodies, parents)]
    n = len(states)
    qpos = rehearsed_qpos(m, states)
    xpos, xquat, xmat = np.empty((n, m.nbody, 3)), np.empty((n, m.nbody, 4)), np.empty((n, m.nbody, 3, 3))
    q, dpos, dquat, dmat = d.qpos, d.xpos, d.xquat, d.xmat.reshape(-1, 3, 3)  # MjData's views, bound once
    for k in range(n):
        q[:] = qpos[k]
        mujoco.mj_kinematics(m, d)
        xpos[k], xquat[k], xmat[k] = dpos, dquat, dmat
    t_rel = np.einsum("knji,knj->kni", xmat[:, parents], xpos[:, bodies] - xpos[:, parents])
    q_rel = _quat_conj_mul(xquat[:, parents], xquat[:, bodies])[..., [1, 2, 3, 0]]  # Foxglove x, y, z, w
    # One template per message, filled by one % per sample with text: t and q of every body
    # that moves, each number written as _TF_BODY writes it (_NUMBER), then the stamp put in
    # for a marker. A body whose joints hold still over the whole timeline (a fixed part,
    # the stowed arm, the wheels unspun: two thirds of them on a drive) has one pose in its
    # parent, written into the template once from the first sample (the other samples'
    # differ from it by rounding alone). A moving body's pose still repeats from sample to
    # sample: each distinct value (by its bits: -0.0 is not 0.0) is formatted once.
    if n == 0:
        return []
    values = np.ascontiguousarray(np.concatenate([t_rel, q_rel], axis=-1))  # (n, bodies, 7)
    bits = values.view(np.uint64)
    moving = _moving_bodies(m, bodies, qpos)
    parts = []
    for head, still, first in zip(frames, ~moving, values[0].tolist()):
        body = (_TF_BODY % tuple(first)).replace("%", "%%") if still else _TF_BODY_TEXT
        parts.append('{"timestamp":' + _STAMP_MARK + "," + (_TF_HEAD % head).replace("%", "%%") + body)
    template = '{"transforms":[' + ",".join(parts) + "]}"
    ns_int = [int(ns) for ns in times_ns]
    stamps = ['{"sec":%d,"nsec":%d}' % divmod(ns, 1_000_000_000) for ns in ns_int]  # noqa: UP031
    rows = [()] * n
    if moving.any():
        distinct, where = np.unique(bits[:, moving].ravel(), return_inverse=True)
        texts = np.array(_format_all(distinct.view(np.float64).tolist()), dtype=object)
        rows = texts[where].reshape(n, -1).tolist()
    return [(ns, (template % tuple(row)).replace(_STAMP_MARK, stamp).encode())
            for ns, stamp, row in zip(ns_int, stamps, rows)]


def scene_messages(timelines: dict[str, Sequence], terrain=None, *, rover: str = C.DEFAULT_ROVER,
                   commands: Iterable = (), epoch_ns: int = 0, primary: str = "quick"):
    """The scene's channels and messages for :func:`rehearsal.outputs.telemetry.write_mcap`:
    ``timelines`` maps a timeline name ("quick", "deep") to its RoverState samples; the
    ``primary`` one's transforms go on ``/rover/bodies``, another's on ``/NAME/rover/bodies``.
    Returns (channels, messages)."""
    m = rover_model(rover)
    timelines = {k: list(v) for k, v in timelines.items() if v}
    all_times = [epoch_ns + time_ns(s.t) for states in timelines.values() for s in states]
    t0 = min(all_times, default=epoch_ns)
    channels = {k: v for k, v in SCENE_CHANNELS.items() if k != BODIES_TOPIC}
    messages = []
    if terrain is not None:
        messages.append((t0, 1, TERRAIN_TOPIC, terrain_update(terrain, t0)))
    rover_ents = []
    for name, states in timelines.items():
        rover_ents += rover_entities(m, name, t0, alpha=None if name == primary else DEEP_ALPHA)
        topic = BODIES_TOPIC if name == primary else f"/{name}{BODIES_TOPIC}"
        channels[topic] = SCENE_CHANNELS[BODIES_TOPIC]
        times = [epoch_ns + time_ns(s.t) for s in states]
        messages += [(ns, 2, topic, data) for ns, data in body_transforms(m, states, times, name)]
    messages.append((t0, 1, ROVER_TOPIC, _scene_update(rover_ents)))
    primary_states = timelines.get(primary) or next(iter(timelines.values()), [])
    messages.append((t0, 1, TARGETS_TOPIC, _scene_update(target_entities(commands, primary_states, terrain, t0))))
    return channels, messages
