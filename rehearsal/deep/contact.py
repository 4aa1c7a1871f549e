"""Deep-sim contact (measured by ``scripts/bench_deepsim.py``: CPU time of one core on
the project's 2-core machine, MuJoCo 4.0.1, Opportunity driving straight at 5 cm/s on
the bundled terrain ``rehearsal/examples/meridiani_patch.npz``, 481 x 481 cells of
5 cm, rms slope 6.8 deg at 5 cm; figures vary by ~10 % run to run on a shared machine).

1. Wheel shape. MuJoCo collides each wheel with every height-field prism under it
   (at most 50 contacts per pair); the cost is in that narrow phase (~80 % of a step
   with cylinders). Steps/s at 2 / 5 / 7.8 ms: cylinder 6.5k / 6.7k / 6.4k (2.9
   contacts per wheel, up to 10-15), ellipsoid 12.6k / 12.5k / 12.3k (1.7, up to 3),
   sphere 16.2k / 16.0k / 15.5k (1.8). Fidelity to the wheel quick-sim settles (a disk
   of radius R_w, :mod:`rehearsal.kinematics.settle`): on ground tilted 10 deg across the wheels
   the cylinder's edge holds the rover 13.9 mm above the disk solution, the sphere
   1.8 mm, the ellipsoid (R_w, R_w, half-width) 0.6 mm. On level or along-track
   ground all three agree with the disk within 0.2 mm.
2. Time step (implicitfast; end of a 20 s drive against the same shape at 2 ms):
   ellipsoid 0.1 mm at 4 ms, 0.0 at 5 ms, 0.1 at 7.8 ms, 0.3 at 10 ms; penetration
   0.4 mm at 2 ms to 0.9 mm at 7.8 ms; no MuJoCo warning in any case, nor in 5 s of
   random control on a bumpy field (3 seeds) at 2 to 16 ms. The contact solref time
   constant (0.02 s) stays above 2 steps up to 10 ms. The differential equality's
   solref (0.005 s) is raised by MuJoCo to 2 steps (15.6 ms at 7.8 ms): its drift
   ``|rocker_l + rocker_r|`` stays below 0.05 deg.
3. Friction. Elliptic cones, mu 0.8 (the model's). MuJoCo's soft friction creeps under
   a sustained load: held on a 20 deg slope the rover slides 96 mm a minute with
   impratio 1, 16 mm with impratio 10, 6 mm with 5 noslip iterations (which cost
   ~20 % of the speed); impratio 10 is free. Parked, deep-sim brakes that creep with
   noslip ("Parked" above); driving, the residual creep, and soil slip
   (10-30 % on 20 deg slopes on Mars, MER.md), are not modelled: deep-sim's slip on
   rigid ground is the kinematic slip of six rate-controlled wheels on rough ground
   (0.2-1 % on the bundled terrain).
4. Height-field resolution (ellipsoid, 7.8 ms; cylinder in brackets): 0.5 cm cells
   0.9k steps/s, up to 50 contacts per wheel (the cap reached) [0.2k, 46]; 1 cm 1.9k,
   10 [0.7k, 38]; 2.5 cm 7.0k, 6 [2.9k, 23]; 5 cm 13.0k, 3 [6.4k, 10]; 10 cm 19.3k, 3
   [12.5k, 6]; 20 cm 23.7k, 3 [16.8k, 6]. Cells finer than ~2 cm cost speed without
   changing what a 0.26 m wheel feels, and below 1 cm they approach the contact cap.
5. Closed loop (this module with the executive at 8 Hz, Python included): DRIVE 2 m
   67x real time (8.6k steps/s), ARC 69x, TURN 46-52x on the bundled terrain (on the
   height field, before item 6).

6. Local ground (:mod:`rehearsal.deep.local_ground`): each wheel against planes fitted
   to the height map under it every step, the height field kept for everything else.
   The contact cost no longer grows with the cells under a wheel: the bundled example's
   six mobility commands with the executive run at 85.1x real time at 5 cm cells and
   72.3x at 2 cm, against 41.1x and 19.1x on the height field (``scripts/bench_deepsim.py
   --only cells``, CPU of one core, shared machine at load 3-4.7; what remains at 2 cm is the body and
   arm against the finer height field, and the rim kernel's denser samples). A wheel then
   has one contact (two on an edge) where the height field gave it 1-3, and MuJoCo's soft
   friction, compliant per contact, crept more: a 30 deg TURN on flat ground ended
   0.22 deg short at impratio 10 (0.15 on the height field); impratio 30 gives the
   height field's 0.15 back at no cost (100: the same; ``bench_deepsim.py --only impratio``).
7. Terrain gate (:mod:`rehearsal.deep.part_gate`, ``part_gate``): with the wheels on the
   local ground, the ~30 other rover parts still met the height field in MuJoCo's narrow
   phase every step (~14 us of a ~72 us step on the bundled terrain); their pairs are now
   switched off while a part cannot reach the field before the next placement. The same
   contacts: the bench's cells sequence ends bit-identical with the gate and without
   (``local_no_gate``), as do the deep-sim tests' (tests/deep/test_part_gate.py).

Choice (:data:`DEFAULT_CONTACT`): ellipsoid wheels of the model's radius and width
against the local ground, time step 1/128 s (7.8 ms: an 8 Hz update is exactly 16
steps), implicitfast, elliptic cones, impratio 30, the model's solref/solimp (0.02 s,
critically damped) and friction. :data:`HFIELD_CONTACT` is the height-field contact as
it was before the local ground (impratio 10), kept selectable (``wheel_ground="hfield"``).
:func:`apply_contact_settings` turns a compiled model into the alternatives for the
bench; :func:`build_deep_model` builds deep-sim's scene.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco

from rehearsal.errors import ArgumentError, SimulationError
from rehearsal.model import constants as C

WHEEL_GEOM_TYPES = ("cylinder", "ellipsoid", "sphere")
#: What the wheels touch: "local" (planes fitted to the height map under each wheel every
#: step, :mod:`rehearsal.deep.local_ground`) or "hfield" (MuJoCo's height-field collision).
WHEEL_GROUNDS = ("local", "hfield")
_GEOM_TYPE = {"cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER, "ellipsoid": mujoco.mjtGeom.mjGEOM_ELLIPSOID,
              "sphere": mujoco.mjtGeom.mjGEOM_SPHERE}
_INTEGRATORS = {"euler": mujoco.mjtIntegrator.mjINT_EULER, "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
                "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST, "rk4": mujoco.mjtIntegrator.mjINT_RK4}
_CONES = {"pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL, "elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC}


@dataclass(frozen=True)
class ContactSettings:
    """Wheel-terrain contact and integration for deep-sim (module docstring for the
    measurements). ``None`` keeps what the model file says."""

    #: Wheel collision shape: "ellipsoid" (semi-axes R_w, R_w, half-width: the wheel's
    #: footprint with a rounded rim), "cylinder" (the MJCF's) or "sphere" (radius R_w).
    wheel_geom: str = "ellipsoid"
    timestep: float | None = 1.0 / 128.0  # 7.8 ms: an 8 Hz update is 16 steps
    integrator: str | None = "implicitfast"
    cone: str | None = "elliptic"
    impratio: float | None = 30.0
    #: Wheel geom solref/solimp/friction (the pair mixes them with the terrain's).
    solref: tuple | None = None
    solimp: tuple | None = None
    friction: tuple | None = None
    #: What the wheels touch (:data:`WHEEL_GROUNDS`; item 6 of the module docstring).
    wheel_ground: str = "local"
    #: The local ground's planes are placed every this many physics steps (8: 62 ms, 3 mm
    #: of travel at 5 cm/s, inside the 1 cm over the lowest rim point within which the
    #: rim-contact kernel reports a second contact, so an edge ahead gets its plane before
    #: the wheel reaches it; measured in item 6).
    ground_update_steps: int = 8
    #: A wheel whose centre moved less than this (m, along each MuJoCo axis) and whose
    #: axle's unit vector less than this (each component) since its planes were placed
    #: keeps them at a placement (:mod:`rehearsal.deep.local_ground`, "Held wheels"). ESTIMATE,
    #: from the bundled sol: a parked wheel (arm and head moves) drifts 0.1-1 um between
    #: placements, a driving one 3 mm; 1 um is a thousandth of the contact's 0.9 mm
    #: penetration. 0: every placement places every wheel.
    ground_hold: float = 1e-6
    #: With the local ground: the height-field pairs of the other rover parts made only
    #: while a part can reach the field before the next placement
    #: (:mod:`rehearsal.deep.part_gate`; the same contacts, ~1/5 of a step saved).
    part_gate: bool = True

    def __post_init__(self):
        if not (isinstance(self.ground_update_steps, int) and self.ground_update_steps >= 1):
            raise ArgumentError(f"ground_update_steps must be an integer >= 1, got {self.ground_update_steps!r}")
        hold = self.ground_hold
        if not (isinstance(hold, (int, float)) and not isinstance(hold, bool) and math.isfinite(hold) and hold >= 0.0):
            raise ArgumentError(f"ground_hold must be a finite number >= 0 (m), got {self.ground_hold!r}")
        if self.wheel_ground not in WHEEL_GROUNDS:
            raise ArgumentError(f"wheel_ground must be one of {', '.join(WHEEL_GROUNDS)}, got {self.wheel_ground!r}")
        if self.wheel_geom not in WHEEL_GEOM_TYPES:
            raise ArgumentError(f"wheel_geom must be one of {', '.join(WHEEL_GEOM_TYPES)}, got {self.wheel_geom!r}")
        if self.integrator is not None and self.integrator not in _INTEGRATORS:
            raise ArgumentError(f"integrator must be one of {', '.join(_INTEGRATORS)}, got {self.integrator!r}")
        if self.cone is not None and self.cone not in _CONES:
            raise ArgumentError(f"cone must be one of {', '.join(_CONES)}, got {self.cone!r}")
        if self.timestep is not None and not (math.isfinite(self.timestep) and self.timestep > 0):
            raise ArgumentError(f"timestep must be finite and > 0, got {self.timestep!r}")


DEFAULT_CONTACT = ContactSettings()
#: The height-field wheel contact deep-sim used before the local ground (item 6).
HFIELD_CONTACT = ContactSettings(wheel_ground="hfield", impratio=10.0)
#: The model file exactly as written (for comparisons in the bench).
MODEL_FILE_CONTACT = ContactSettings(wheel_geom="cylinder", timestep=None, integrator=None, cone=None,
                                     wheel_ground="hfield")


def build_deep_model(terrain, rover: str = C.DEFAULT_ROVER,
                     settings: ContactSettings = DEFAULT_CONTACT) -> mujoco.MjModel:
    """The deep-sim scene: :func:`rehearsal.model.scene.build_model` with the wheels'
    local ground when ``settings.wheel_ground`` is "local"
    (:func:`rehearsal.deep.local_ground.add_local_ground`; the planes need
    :class:`~rehearsal.deep.local_ground.LocalGround` placing them every step), then
    :func:`apply_contact_settings`."""
    from rehearsal.deep.local_ground import add_local_ground
    from rehearsal.model.scene import build_model

    edit = add_local_ground if settings.wheel_ground == "local" else None
    return apply_contact_settings(build_model(terrain, rover, edit=edit), settings)


def _wheel_dims(model: mujoco.MjModel, gid: int) -> tuple[float, float]:
    """(radius, half-width) of a wheel geom of any supported type."""
    t, s = model.geom_type[gid], model.geom_size[gid]
    if t == mujoco.mjtGeom.mjGEOM_CYLINDER:
        return float(s[0]), float(s[1])
    if t == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
        return float(s[0]), float(s[2])
    if t == mujoco.mjtGeom.mjGEOM_SPHERE:
        return float(s[0]), float(s[0])
    raise SimulationError(f"unsupported wheel geom type {t}")


def apply_contact_settings(model: mujoco.MjModel, settings: ContactSettings = DEFAULT_CONTACT,
                           half_width: float | None = None) -> mujoco.MjModel:
    """Apply ``settings`` to a compiled scene in place (and return it).

    The wheel's collision shape changes its ``geom_type``/``geom_size`` and the bounds
    the broad phase uses (``geom_rbound``, ``geom_aabb``); its frame (z along the axle),
    mass and inertia stay the model's. ``half_width`` is the wheel's (needed to turn a
    sphere back into a cylinder; default: read from the geom)."""
    for name in C.WHEEL_GEOMS:
        gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)
        r, hw = _wheel_dims(model, gid)
        hw = hw if half_width is None else float(half_width)
        kind = settings.wheel_geom
        model.geom_type[gid] = _GEOM_TYPE[kind]
        if kind == "cylinder":
            model.geom_size[gid] = (r, hw, 0.0)
            half, rbound = (r, r, hw), math.hypot(r, hw)
        elif kind == "ellipsoid":
            model.geom_size[gid] = (r, r, hw)
            half, rbound = (r, r, hw), max(r, hw)
        else:
            model.geom_size[gid] = (r, 0.0, 0.0)
            half, rbound = (r, r, r), r
        model.geom_rbound[gid] = rbound
        model.geom_aabb[gid] = (0.0, 0.0, 0.0, *half)
        if settings.solref is not None:
            model.geom_solref[gid] = settings.solref
        if settings.solimp is not None:
            model.geom_solimp[gid] = settings.solimp
        if settings.friction is not None:
            model.geom_friction[gid] = settings.friction
    if settings.timestep is not None:
        model.opt.timestep = settings.timestep
    if settings.integrator is not None:
        model.opt.integrator = _INTEGRATORS[settings.integrator]
    if settings.cone is not None:
        model.opt.cone = _CONES[settings.cone]
    if settings.impratio is not None:
        model.opt.impratio = settings.impratio
    return model
