"""Configuration kinematics: the rocker-bogie rover settled on a height map (seed §2.1-2.2).

Given the commanded site-frame position ``(x, y)`` of the rover-frame origin and the
heading, :func:`settle` finds the six remaining coordinates

    q = (e, roll, pitch, r, b_l, b_r)

(``e`` the elevation of the rover-frame origin, up positive, so ``position[2] = -e``;
``r`` the rocker angle; ``b_l, b_r`` the bogie angles, all MJCF joint angles, zero in the
nominal stance) at which the rover rests on the terrain under gravity. Frames are MER's
(``reference/MER.md``): site x north, y east, z down; rover x forward, y right, z down;
``R = Rz(heading) Ry(pitch) Rx(roll)``.

Kinematics (``rover.py``). Side s has rocker angle ``r_s`` with ``r_left = r``,
``r_right = -r``: the differential, seed eq. (1) ``Theta_1 + Theta_2 = 0``, built in
exactly (the MJCF ties ``rocker_left = -rocker_right`` about parallel axes). In the
rover frame

    front wheel     c = P_s + R(u_s, r_s) (c0 - P_s)
    bogie pivot     B = P_s + R(u_s, r_s) (B0 - P_s)
    middle, rear    c = B + R(u_s, r_s) R(v_s, b_s) (c0 - B0)

and in the site frame ``C = p + R c``, ``p = (x, y, -e)``. A corner wheel's axle is its
link rotation times ``R(k, delta) a0``: steering ``delta`` turns the disk about the
steering axis k through the wheel centre, changing the disk plane, not the centre.

Contact: seed eqs. (2)-(7), made geometric. Wheel i is the MJCF's collision wheel: an
ellipsoid with semi-axes (R_w, R_w, w) about centre C, w the half-width along the axle
a (the rim rounded over the 16 cm tread; ``RoverGeometry.wheel_profile``; a cylinder
geom gives a flat tread). With ``e1`` the unit projection of the site down axis on the
wheel's mid-plane and ``e2 = a x e1`` (horizontal), its surface is

    X(phi, s) = C + s a + rho(s) (cos phi e1 + sin phi e2),   rho(s) = R_w sqrt(1 - s^2/w^2)

and the clearance is

    g_i(q) = min_{phi, s} f,   f = -X_z - h(X_x, X_y)

(the elevation of the surface point minus the ground beneath it). The ground h is the
height map as MuJoCo's height field triangulates it (each cell two planar triangles
split along its (i+1, j)-(i, j+1) diagonal; :func:`_height`): the deep-sim's ground,
so the two simulators rest the rover on one surface (the bilinear map differs inside
a cell by up to a quarter of the cell's twist, ~5 mm on a rock's flank). On a plane
the lowest point of the wheel is the rim point under its centre, as for a disk of
radius R_w. The ground being planar triangles, the least clearance is found exactly
(:func:`_exact_min`): it is the lowest of the wheel's support point along each
triangle's normal (where that lies over the triangle: a face contact), its support
point within the vertical plane of each triangle edge (where that lies over the edge:
the wheel on a crease, a rock's rim, a step's top) and the underside over each node (a
rock's peak), all in closed form. That is the first contact row of the wheel. The
other local minima (a wheel against a rock edge touches the edge and the ground at
once) come from sampling the underside: the rim angles within ``RIM_ARC`` of the point
under the centre (spaced at most half a terrain cell) at odd stations across the
tread (at most a cell apart); the lowest sampled local minima are refined by line
searches of the vertical clearance ``-z_under(x, y) - h(x, y)`` (z_under the underside
of the ellipsoid, a quadratic's root) along site x, y and the cell diagonal, the
directions of the ground's creases, each ending on the crease it crossed if that is
lower, and then on the support point of the face beneath. The two lowest distinct
minima (two samples apart in angle or across the tread) are the wheel's contact rows
2i and 2i+1 (one smooth row would be the kinked min of the two); a wheel with one
minimum gets an inert second row. The row gradient follows from the envelope theorem, with the
contact point X* moving as a point of the link that carries the wheel:

    dg/dq_k = w . dX*/dq_k,   w = (-h_x, -h_y, -1) at X*,
    dX*/de = (0, 0, -1),   dX*/droll = (R e_x) x (X* - p),   dX*/dpitch = (Rz e_y) x (X* - p),
    dX*/dr = +-(R u_s) x (X* - p - R P_s),   dX*/db_s = (R R(u_s, r_s) v_s) x (X* - p - R B)

so ``dg/de = 1``. ``(h_x, h_y)`` is the slope of the plane tangent to the wheel at X*
(the wheel's surface normal n: ``h_x = n_x / n_z``): at a minimum on smooth ground it is
the ground's slope, and on a crease or a vertex, where the ground has none, it is the
normal of the contact (a convex wheel on an edge or a point).

Gravity. The potential energy is ``M g E(q)``, E the elevation of the centre of mass of
the body (with the arm at ``idd``, stowed by default, mast and antenna at their zero
angles; :func:`~rehearsal.model.rover.body_com_with_arm`), the two rocker subtrees
and the two bogie subtrees (masses and CoMs from :class:`~rehearsal.model.rover.RoverGeometry`,
each CoM moving with its link; ``dE/dq`` by the same lever formulas with
``w = (0, 0, -1)``). The resting pose is the static equilibrium

    minimise E(q)  subject to  g_j(q) >= 0 (the 12 contact rows),
                               r, b_l, b_r within their bumper stops.

KKT: ``grad E = sum_j lambda_j grad g_j + sum_k nu_k grad c_k`` with
``lambda, nu >= 0``. ``lambda_j M g`` is the vertical component of the static contact
force (frictionless normal contact; x, y and heading are held at the rover-frame origin,
as a drive holds them), the per-wheel sum is ``loads`` and ``sum loads = M g``. With all
six wheels loaded at one point each this is exactly seed eqs. (1)-(7), and
``lambda = J^-T grad E``.

Solver: the seed's Newton-type method with contact weights and relaxation, written as
sequential linear programming with an active set. Each iteration linearises at q and
solves

    min_d  grad E . d   s.t.  g + J d >= 0,  stops on r, b_l, b_r,  |d_k| <= Delta_k

(28 rows: 12 contacts, 6 stops, 10 trust bounds on the five angles; e needs none since
every contact bounds it from below) by a dense simplex method, warm-started from the
previous basis. The basis is the working set of six active rows, at the solution
usually the six wheels, or five wheels and a bumper stop. In it
``d = -A_B^-1 c_B`` is exactly the Newton step on the active equations (the seed's
weighted residuals: weight 1 for a contact in the basis, 0 for a relaxed one), and
``mu = A_B^-T grad E`` are the contact loads and the stop reactions. The simplex pivots
are the seed's search for separation and stops:

* a contact with a negative load leaves the basis (the wheel lifts: its weight relaxes
  to 0) and the rover moves along the edge that lowers its CoM (primal simplex) until
  the first other row becomes active (ratio test): another wheel touches down, a joint
  reaches its bumper stop, or a trust bound is hit (re-linearise and go on);
* a lifted wheel whose linearised clearance goes negative, or a joint driven past its
  stop, enters the basis, and the row with the smallest load-to-rate ratio leaves
  (dual simplex). A stop in the basis is an equality whose multiplier sign says
  whether the stop really pushes.

Globalisation: a backtracking line search on the exact penalty
``phi = E + rho sum_j max(0, -g_j)`` (rho above the largest load), and trust bounds
that shrink after a cut step. Converged: the active contacts touch within
``RESIDUAL_TOL``, no rim penetrates by more than that, no trust bound carries a load
and the LP step vanishes. The basis is then optimal: every active wheel carries a
non-negative load and every stop pushes the right way.

Starts and the global search. A cold start fits a plane to the ground under the
nominal wheels (the highest point of each footprint, or the point under each centre),
puts the rover parallel to it at ride height and drops it until the lowest rim
touches. A warm start (``initial``, a nearby result) reuses its coordinates and basis;
:func:`settle_path` also extrapolates along the path while the active set holds, so a
drive settles in one or two Newton steps a pose. Rough ground can hold more than one
resting state (a bogie see-sawing on a rock). A cold settle tries both cold starts. A
warm settle that ends with a lifted wheel, a stop or no convergence also tries both.
Of the converged results the lowest centre of mass wins: the state gravity chooses.
Otherwise a warm start stays on its branch. ``iterations`` counts the Newton steps
of every start tried.

Non-convergence (e.g. a rover tipping over a cliff: tilt past ``MAX_TILT``) is
reported as ``converged=False``, never raised; off-map queries clamp to the map edge
and set ``off_map``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from rehearsal.jit import INNER
from rehearsal.model import constants as C
from rehearsal.errors import ArgumentError
from rehearsal.kinematics.arm import STOW
from rehearsal.model.rover import RoverGeometry, body_com_with_arm, load_rover
from rehearsal.model.terrain import Terrain
from rehearsal.model.terrain.kernels import cell

MARS_GRAVITY = C.MARS_GRAVITY

# --- tolerances and limits (numerical choices, not physics) -------------------------------

#: Active contacts touch within this, and no wheel penetrates more (m).
RESIDUAL_TOL = 1e-6
#: LP step below which the iteration has converged (m, rad).
STEP_TOL = 1e-7
#: Predicted decrease of E (m of CoM height) below which it has converged.
DECREASE_TOL = 1e-10
#: An unloaded wheel this close to the ground still counts as touching (m).
CONTACT_TOL = 1e-4
#: Newton (SLP) iterations per settle before reporting non-convergence.
MAX_ITER = 40
#: Backtracking halvings per line search.
MAX_BACKTRACK = 12
#: Largest angle step per iteration, per coordinate roll, pitch, rocker, bogie l/r (rad).
TRUST_MAX = np.array([0.2, 0.2, 0.2, 0.3, 0.3])
#: Tilt past which the rover has tipped over: give up (rad, 70 deg).
MAX_TILT = 1.2217
#: Rim samples: at least this many over the sampled arc, finer than half a terrain cell
#: along the rim.
RIM_MIN_SAMPLES = 17
RIM_MAX_SAMPLES = 96
#: Half-angle of the sampled rim arc either side of the rim point under the centre (rad,
#: 120 deg). The lowest clearance of a convex wheel is on its underside (a point above
#: another of the wheel never touches first); with the axle tilted up to ~40 deg to the
#: horizontal the underside stays within this arc.
RIM_ARC = 2.0 * math.pi / 3.0
#: Stations across the tread: an odd number, at least this many, at most one terrain cell
#: apart, out to TREAD_EDGE of the half-width (the ellipsoid's flanks beyond face sideways).
TREAD_MIN_STATIONS = 3
TREAD_MAX_STATIONS = 9
TREAD_EDGE = 0.95
#: How far along the axle the refinement may go, fraction of the half-width.
TREAD_TIP = 0.999
#: Refining an ellipsoid wheel's minimum: golden sections along site x, y and the cell
#: diagonal, twice, the first round over +-XY_SPAN terrain cells, the second over half.
XY_SPAN = 0.75
XY_PASSES = 6
XY_SHRINK = 0.3
XY_GOLDEN_ITERS = 12
#: Faces tried for the exact minimum's first cut: the one under the wheel's lowest point,
#: then the one under the support point found, and so on (a search order, not a result).
FACE_GUESSES = 3
#: The rounding allowance of those skips (m): an element whose lower bound comes within
#: this of the cut is evaluated. The bound of the face under a level wheel's lowest point
#: equals that face's clearance, and rounding may put it a hair above the cut it set.
PRUNE_SLACK = 1e-9
#: A sampled minimum further than this above the best refined one is kept as sampled
#: (an upper bound of its local minimum: a row that is not about to touch), m.
REFINE_MARGIN = 0.01
#: Golden-section steps refining each sampled minimum (bracket shrinks 0.618^n).
GOLDEN_ITERS = 12
#: Sampled minima within this of the best one are refined too (m), the lowest three.
RIM_REFINE_MARGIN = 0.01
#: The contact normal is the wheel's surface normal unless it is this close to horizontal
#: (cosine of its angle to the vertical), where the terrain gradient is used.
NORMAL_MIN_Z = 0.05
#: Tolerance for a joint angle to count as at its bumper stop (rad).
STOP_TOL = 1e-6

LIMIT_JOINTS = (C.ROCKER_JOINTS[0], C.ROCKER_JOINTS[1], C.BOGIE_JOINTS[0], C.BOGIE_JOINTS[1])

# Rows of the LP: 0-11 contacts (two rim candidates per wheel: rows 2i, 2i+1), 12-17
# stops (r lo, r hi, bl lo, bl hi, br lo, br hi), 18-27 trust bounds (roll, pitch, r, bl,
# br; lower then upper).
_N_CONTACT = 12
_R_STOP = 12
_R_TRUST = 18
_N_ROWS = 28
#: Clearance given to an inert contact row (a wheel with a single rim minimum), m.
_FAR = 1.0
#: A trust bound left in the final basis with a larger multiplier means a stall, not a
#: constrained minimum (m of CoM height per rad).
TRUST_MU_TOL = 1e-7

# Flat layout of the packed rover geometry (see _pack_rover).
_G_RADIUS = 0
_G_C0 = 1
_G_A0 = 19
_G_PIVOT = 37
_G_U = 43
_G_B0 = 49
_G_V = 55
_G_STEER = 61
_G_MBODY = 73
_G_CBODY = 74
_G_MROCK = 77
_G_CROCK = 79
_G_MBOG = 85
_G_CBOG = 87
_G_BOUNDS = 93
_G_RRANGE = 99
_G_HALF_WIDTH = 103
_G_PROFILE = 104  # 1 ellipsoid tread (the MJCF's), 0 flat (cylinder)
_G_SIZE = 105

# Flat layout of one settled pose (row of the output array).
_O_Q = 0
_O_G = 6
_O_P = 12
_O_C = 30
_O_A = 48
_O_MU = 66
_O_ITER = 72
_O_CONV = 73
_O_RES = 74
_O_COM = 75
_O_EXOTIC = 78
_O_POS = 79
_O_ROCKER = 82
_O_CONTACT = 84
_O_LIMITS = 90
_O_OFFMAP = 94
_O_LIFTED_MASK = 95
_O_LIMITS_MASK = 96
_O_HEADING = 97  # in: the heading to settle at (with x, y in _O_POS, _O_POS + 1)
_O_SIZE = 98

#: Wheel index -> corner (steering) index in constants.CORNER_WHEELS order, -1 for none.
_STEER_OF_WHEEL = tuple(C.CORNER_WHEELS.index(w) if w in C.CORNER_WHEELS else -1 for w in C.WHEELS)


# --- small vector helpers ---------------------------------------------------------------


@njit(**INNER)
def _axis_rot(ax, ay, az, t, M):
    """Rotation by t about the unit axis (ax, ay, az), into the 3x3 M (Rodrigues)."""
    c = math.cos(t)
    s = math.sin(t)
    k = 1.0 - c
    M[0, 0] = c + ax * ax * k
    M[0, 1] = ax * ay * k - az * s
    M[0, 2] = ax * az * k + ay * s
    M[1, 0] = ay * ax * k + az * s
    M[1, 1] = c + ay * ay * k
    M[1, 2] = ay * az * k - ax * s
    M[2, 0] = az * ax * k - ay * s
    M[2, 1] = az * ay * k + ax * s
    M[2, 2] = c + az * az * k


@njit(**INNER)
def _mv(M, x, y, z):
    return (M[0, 0] * x + M[0, 1] * y + M[0, 2] * z,
            M[1, 0] * x + M[1, 1] * y + M[1, 2] * z,
            M[2, 0] * x + M[2, 1] * y + M[2, 2] * z)


@njit(**INNER)
def _mm(A, B, out):
    for i in range(3):
        for j in range(3):
            out[i, j] = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j]


@njit(**INNER)
def _lever(wx, wy, wz, ox, oy, oz, rx, ry, rz):
    """w . (omega x r): the rate of g = w . X for X turning about axis omega, lever r."""
    return wx * (oy * rz - oz * ry) + wy * (oz * rx - ox * rz) + wz * (ox * ry - oy * rx)


@njit(**INNER)
def _subtree_terms(m, X, pz, rex, rey, rez, pyx, pyy, sign, rux, ruy, ruz, spx, spy, spz):
    """What a suspension subtree of mass m with CoM X (site frame, relative to p) adds
    to the CoM sums (m z, m x, m y) and to dE/d(roll, pitch, rocker): each CoM turns
    with the body about the roll and pitch axes and with its rocker about the pivot."""
    return (m * (pz + X[2]), m * X[0], m * X[1],
            m * _lever(0.0, 0.0, -1.0, rex, rey, rez, X[0], X[1], X[2]),
            m * _lever(0.0, 0.0, -1.0, pyx, pyy, 0.0, X[0], X[1], X[2]),
            sign * m * _lever(0.0, 0.0, -1.0, rux, ruy, ruz, X[0] - spx, X[1] - spy, X[2] - spz))


# --- wheel clearance --------------------------------------------------------------------


@njit(**INNER)
def _height(elev, res, ox, oy, x, y):
    """The ground the wheels rest on, ``(h, dh/dx, dh/dy)`` at site (x, y): the height map
    as MuJoCo's height field triangulates it (the deep-sim's ground), each cell split
    along the diagonal from node (i+1, j) to (i, j+1) into two planar triangles. Off the
    map the point is clamped to the edge, the gradient along a clamped axis 0, as
    :func:`bilinear` does (the two agree on every node and cell edge)."""
    nx, ny = elev.shape
    if not (math.isfinite(x) and math.isfinite(y)):
        return math.nan, math.nan, math.nan
    i, j, s, t, gx_on, gy_on = cell(nx, ny, res, ox, oy, x, y)
    if s + t <= 1.0:
        h00 = elev[i, j]
        a = elev[i + 1, j] - h00
        b = elev[i, j + 1] - h00
        return h00 + s * a + t * b, gx_on * a / res, gy_on * b / res
    h11 = elev[i + 1, j + 1]
    a = h11 - elev[i, j + 1]
    b = h11 - elev[i + 1, j]
    return h11 - (1.0 - s) * a - (1.0 - t) * b, gx_on * a / res, gy_on * b / res


@njit(**INNER)
def _turn(ck, sk, t):
    """(cos, sin) of phi_k + t (|t| <= a few sample spacings) from (ck, sk) = (cos, sin)
    phi_k: angle addition and a Taylor series instead of trig."""
    t2 = t * t
    st = t * (1.0 - t2 / 6.0 * (1.0 - t2 / 20.0 * (1.0 - t2 / 42.0 * (1.0 - t2 / 72.0 * (1.0 - t2 / 110.0)))))
    ct = 1.0 - t2 / 2.0 * (1.0 - t2 / 12.0 * (1.0 - t2 / 30.0 * (1.0 - t2 / 56.0 * (1.0 - t2 / 90.0))))
    return ck * ct - sk * st, sk * ct + ck * st


@njit(**INNER)
def _tread_radius(wf, s):
    """Radius of the wheel's cross-section at station s along the axle: the ellipsoid's
    R sqrt(1 - (s/w)^2), or R for a flat (cylinder) tread."""
    if wf[13] < 0.5:
        return wf[11]
    u = s / wf[12]
    return wf[11] * math.sqrt(max(0.0, 1.0 - u * u))


@njit(**INNER)
def _surface_f(elev, res, ox, oy, wf, c, s, sl, rho):
    """Clearance of the wheel surface point at rim direction (c, s) = (cos, sin) phi and
    station sl along the axle, cross-section radius rho. ``wf`` is the wheel frame
    (C, e1, e2_xy, a, R, w, profile)."""
    px = wf[0] + sl * wf[8] + rho * (c * wf[3] + s * wf[6])
    py = wf[1] + sl * wf[9] + rho * (c * wf[4] + s * wf[7])
    pz = wf[2] + sl * wf[10] + rho * c * wf[5]  # e2 is horizontal
    h, _, _ = _height(elev, res, ox, oy, px, py)
    return -pz - h


@njit(**INNER)
def _surface_at(elev, res, ox, oy, wf, ck, sk, sl, rho, x, along_tread):
    """The clearance along one coordinate: x the station (along_tread 1.0, at rim direction
    (ck, sk)) or the rim-angle offset from (ck, sk) (at station sl, radius rho)."""
    if along_tread > 0.5:
        return _surface_f(elev, res, ox, oy, wf, ck, sk, x, _tread_radius(wf, x))
    c, s = _turn(ck, sk, x)
    return _surface_f(elev, res, ox, oy, wf, c, s, sl, rho)


@njit(**INNER)
def _golden(elev, res, ox, oy, wf, ck, sk, sl, rho, lo, hi, along_tread):
    """Golden-section minimum of the clearance along one coordinate over [lo, hi]:
    along_tread 1.0 the station, 0.0 the rim angle (a float: a literal bool or int would
    have numba compile this and :func:`_surface_at` once for each value)."""
    gr = 0.6180339887498949
    a = lo
    b = hi
    c = b - gr * (b - a)
    d = a + gr * (b - a)
    fc = _surface_at(elev, res, ox, oy, wf, ck, sk, sl, rho, c, along_tread)
    fd = _surface_at(elev, res, ox, oy, wf, ck, sk, sl, rho, d, along_tread)
    for _ in range(GOLDEN_ITERS):
        if fc < fd:
            b = d
            d = c
            fd = fc
            c = b - gr * (b - a)
            fc = _surface_at(elev, res, ox, oy, wf, ck, sk, sl, rho, c, along_tread)
        else:
            a = c
            c = d
            fc = fd
            d = a + gr * (b - a)
            fd = _surface_at(elev, res, ox, oy, wf, ck, sk, sl, rho, d, along_tread)
    if fc < fd:
        return c, fc
    return d, fd


@njit(**INNER)
def _underside(wf, x, y):
    """Depth (z, down) of the underside of the ellipsoid wheel at site (x, y): the larger
    root of the quadratic where the vertical line meets it; NaN outside its shadow.
    ``wf[14:17]`` hold 1/R^2, 1/w^2 and 1/(2 A), A the quadratic's leading coefficient."""
    dx = x - wf[0]
    dy = y - wf[1]
    u0 = dx * wf[3] + dy * wf[4]
    v0 = dx * wf[6] + dy * wf[7]
    t0 = dx * wf[8] + dy * wf[9]
    b = 2.0 * (u0 * wf[5] * wf[14] + t0 * wf[10] * wf[15])
    c = (u0 * u0 + v0 * v0) * wf[14] + t0 * t0 * wf[15] - 1.0
    disc = b * b - 2.0 * c / wf[16]
    if disc < 0.0:
        return math.nan
    return wf[2] + (math.sqrt(disc) - b) * wf[16]


@njit(**INNER)
def _clear_xy(elev, res, ox, oy, wf, x, y):
    """Clearance of the ellipsoid wheel above site (x, y): terrain to underside, vertical;
    a large value outside the shadow."""
    z = _underside(wf, x, y)
    if math.isnan(z):
        return 1e3
    h, _, _ = _height(elev, res, ox, oy, x, y)
    return -z - h


@njit(**INNER)
def _golden_xy(elev, res, ox, oy, wf, x, y, dx, dy, lo, hi):
    """Minimum of the clearance along the line (x, y) + tau (dx, dy), tau in [lo, hi]:
    golden sections, then the ground's creases crossed next to that point (grid lines
    and cell diagonals, where a kink's minimum lies exactly). Returns (tau, g)."""
    gr = 0.6180339887498949
    a = lo
    b = hi
    c = b - gr * (b - a)
    d = a + gr * (b - a)
    fc = _clear_xy(elev, res, ox, oy, wf, x + c * dx, y + c * dy)
    fd = _clear_xy(elev, res, ox, oy, wf, x + d * dx, y + d * dy)
    for _ in range(XY_GOLDEN_ITERS):
        if fc < fd:
            b = d
            d = c
            fd = fc
            c = b - gr * (b - a)
            fc = _clear_xy(elev, res, ox, oy, wf, x + c * dx, y + c * dy)
        else:
            a = c
            c = d
            fc = fd
            d = a + gr * (b - a)
            fd = _clear_xy(elev, res, ox, oy, wf, x + d * dx, y + d * dy)
    t, g = (c, fc) if fc < fd else (d, fd)
    u0 = (x - ox) / res
    v0 = (y - oy) / res
    du = dx / res
    dv = dy / res
    for fam in range(3):
        rate = du if fam == 0 else (dv if fam == 1 else du + dv)
        if abs(rate) < 1e-9:
            continue
        w0 = u0 if fam == 0 else (v0 if fam == 1 else u0 + v0)
        tc = (math.floor(w0 + t * rate + 0.5) - w0) / rate
        if lo <= tc <= hi:
            gc = _clear_xy(elev, res, ox, oy, wf, x + tc * dx, y + tc * dy)
            if gc < g:
                t, g = tc, gc
    return t, g


@njit(**INNER)
def _refine_xy(elev, res, ox, oy, wf, x, y, g):
    """Refine a sampled minimum of the ellipsoid wheel's clearance at site (x, y) by line
    searches along x, y and the cells' diagonal in turn. The ground's creases run along
    exactly these lines, so each search can follow a crease to its lowest point, and
    creases meeting at a node lead to that vertex. Returns (x, y, g)."""
    span = XY_SPAN * res
    r = math.sqrt(0.5)
    for p in range(XY_PASSES):
        d = p % 3
        dx = 1.0 if d == 0 else (0.0 if d == 1 else r)
        dy = 0.0 if d == 0 else (1.0 if d == 1 else -r)
        t, gt = _golden_xy(elev, res, ox, oy, wf, x, y, dx, dy, -span, span)
        if gt < g:
            g = gt
            x += t * dx
            y += t * dy
        if d == 2:
            span *= XY_SHRINK
    return x, y, g


@njit(**INNER)
def _lowest_vertex(elev, res, ox, oy, wf, ellipsoid):
    """The grid nodes under the wheel's footprint: (g, x, y, hmax) with g the least
    clearance of a node under an ellipsoid wheel (a rock's peak or a step's corner it
    rests on; inf if none) at (x, y), and hmax the highest node, the ground's highest
    point there (the surface interpolates its nodes)."""
    nx, ny = elev.shape
    ext = max(wf[11], wf[12])
    # the ellipsoid's shadow, with a hair to spare: no node outside it meets the wheel
    R2 = wf[11] * wf[11]
    W2 = wf[12] * wf[12]
    ex = math.sqrt(R2 * (wf[3] * wf[3] + wf[6] * wf[6]) + W2 * wf[8] * wf[8]) * (1.0 + 1e-9) + 1e-12
    ey = math.sqrt(R2 * (wf[4] * wf[4] + wf[7] * wf[7]) + W2 * wf[9] * wf[9]) * (1.0 + 1e-9) + 1e-12
    i0 = min(max(math.floor((wf[0] - ext - ox) / res), 0), nx - 1)
    i1 = max(min(math.ceil((wf[0] + ext - ox) / res), nx - 1), 0)
    j0 = min(max(math.floor((wf[1] - ext - oy) / res), 0), ny - 1)
    j1 = max(min(math.ceil((wf[1] + ext - oy) / res), ny - 1), 0)
    gbest = np.inf
    hmax = -np.inf
    xb = 0.0
    yb = 0.0
    for i in range(i0, i1 + 1):
        x = ox + i * res
        inside = ellipsoid and abs(x - wf[0]) <= ex
        for j in range(j0, j1 + 1):
            hij = elev[i, j]
            hmax = max(hmax, hij)
            if inside:
                y = oy + j * res
                if abs(y - wf[1]) > ey:
                    continue
                z = _underside(wf, x, y)
                if not math.isnan(z) and -z - hij < gbest:
                    gbest, xb, yb = -z - hij, x, y
    return gbest, xb, yb, hmax


@njit(**INNER)
def _support(cx, cy, cz, e1x, e1y, e1z, e2x, e2y, ax, ay, az, R, W, gx, gy):
    """The wheel ellipsoid's support point (site frame) toward a plane of slopes (gx, gy):
    its lowest point against that plane. Centre C, rim axes e1 (down-ish), e2 (e2z = 0),
    axle a; semi-axes R (rim) and W (half width)."""
    w0 = -gx * e1x - gy * e1y - e1z
    w1 = -gx * e2x - gy * e2y
    w2 = -gx * ax - gy * ay - az
    nm = math.sqrt(R * R * (w0 * w0 + w1 * w1) + W * W * w2 * w2)
    k0 = R * R * w0 / nm
    k1 = R * R * w1 / nm
    k2 = W * W * w2 / nm
    return (cx - k0 * e1x - k1 * e2x - k2 * ax, cy - k0 * e1y - k1 * e2y - k2 * ay, cz - k0 * e1z - k2 * az)


@njit(**INNER)
def _exact_min(elev, res, ox, oy, wf, gv, xv, yv):
    """The exact least clearance of the ellipsoid wheel over the triangulated ground under
    it, (g, x, y, z) of the contact: the lowest of the wheel's support point along each
    triangle's normal (where it lies over that triangle), its support point within the
    vertical plane of each triangle edge (where it lies over the edge: a crease, the rim
    of a rock) and the underside over each node (a vertex: ``(gv, xv, yv)``, the node
    :func:`_lowest_vertex` found, inf if none). Creases the samples straddle cannot hide
    from it. Cells, edges and faces whose ground stays too far below the wheel to beat the
    best so far are skipped (the wheel lies within the sphere of its largest radius of
    curvature at its lowest point), the best starting from the node and a face contact
    near that point; the elements are visited in one fixed order and the first lowest is
    kept, so the skips never change the result."""
    cx, cy, cz = wf[0], wf[1], wf[2]
    e1x, e1y, e1z, e2x, e2y = wf[3], wf[4], wf[5], wf[6], wf[7]
    ax, ay, az = wf[8], wf[9], wf[10]
    R = wf[11]
    W = wf[12]
    nx, ny = elev.shape
    # the wheel's shadow: its extent in x and y, and its lowest point B
    ex = math.sqrt(R * R * (e1x * e1x + e2x * e2x) + W * W * ax * ax)
    ey = math.sqrt(R * R * (e1y * e1y + e2y * e2y) + W * W * ay * ay)
    i0 = min(max(math.floor((cx - ex - ox) / res), 0), nx - 1)
    i1 = max(min(math.floor((cx + ex - ox) / res) + 1, nx - 1), 0)
    j0 = min(max(math.floor((cy - ey - oy) / res), 0), ny - 1)
    j1 = max(min(math.floor((cy + ey - oy) / res) + 1, ny - 1), 0)
    nb = math.sqrt(R * R * e1z * e1z + W * W * az * az)
    bot_x = cx + (R * R * e1z * e1x + W * W * az * ax) / nb
    bot_y = cy + (R * R * e1z * e1y + W * W * az * ay) / nb
    bot_e = -(cz + nb)
    # the underside rises at least d^2 / (2 rho) at d from B, rho = R^2 / W the largest
    # radius of curvature of the ellipsoid (it lies within the sphere of radius rho at B)
    inv2rho = 0.5 * W / (R * R)
    # the vertices, a bound for skipping edges and faces: the lowest node's clearance
    gb = gv
    bx, by, bz = cx, cy, cz
    if gv < np.inf:
        bx, by, bz = xv, yv, _underside(wf, xv, yv)
    # a tighter cut for the skipping: the clearance of a face contact near B (the loop
    # below finds it again in its turn; the cut only skips what cannot be the lowest)
    cut = gb
    fx, fy = bot_x, bot_y
    for _ in range(FACE_GUESSES):
        u = (fx - ox) / res
        v = (fy - oy) / res
        if not (0.0 <= u < nx - 1 and 0.0 <= v < ny - 1):
            break
        i = int(u)
        j = int(v)
        lower = (u - i) + (v - j) <= 1.0
        h00, h10, h01, h11 = elev[i, j], elev[i + 1, j], elev[i, j + 1], elev[i + 1, j + 1]
        if lower:
            gx, gy, h0 = (h10 - h00) / res, (h01 - h00) / res, h00
        else:
            gx, gy, h0 = (h11 - h01) / res, (h11 - h10) / res, h01 + h10 - h11
        X, Y, Z = _support(cx, cy, cz, e1x, e1y, e1z, e2x, e2y, ax, ay, az, R, W, gx, gy)
        px = ox + i * res
        py = oy + j * res
        s = (X - px) / res
        t = (Y - py) / res
        if 0.0 <= s <= 1.0 and 0.0 <= t <= 1.0 and ((s + t <= 1.0) == lower):
            cut = min(cut, -gx * X - gy * Y - Z + gx * px + gy * py - h0)
            break
        fx, fy = X, Y  # the face under that support point next
    for i in range(i0, i1 + 1):
        px = ox + i * res
        for j in range(j0, j1 + 1):
            py = oy + j * res
            pz = elev[i, j]
            # the edges and faces of cell (i, j): skip it where the ground is too low to touch
            dx = max(px - bot_x, 0.0, bot_x - px - res)
            dy = max(py - bot_y, 0.0, bot_y - py - res)
            hi = pz
            if i + 1 < nx:
                hi = max(hi, elev[i + 1, j])
            if j + 1 < ny:
                hi = max(hi, elev[i, j + 1])
                if i + 1 < nx:
                    hi = max(hi, elev[i + 1, j + 1])
            lift = bot_e + (dx * dx + dy * dy) * inv2rho
            if lift - hi > cut + PRUNE_SLACK:
                continue
            for e in range(3):  # along x, along y, the cell's diagonal (i+1, j)-(i, j+1)
                i_a = i + 1 if e == 2 else i
                di = 1 if e == 0 else (0 if e == 1 else -1)
                dj = 0 if e == 0 else 1
                if not (i_a < nx and 0 <= i_a + di < nx and j + dj < ny):
                    continue
                qx = ox + i_a * res
                qz = elev[i_a, j]
                # the same bound for the edge alone: its own distance from B and its nodes
                if e == 0:
                    de = dx * dx + (py - bot_y) * (py - bot_y)
                elif e == 1:
                    de = (px - bot_x) * (px - bot_x) + dy * dy
                else:
                    de = dx * dx + dy * dy
                if bot_e + de * inv2rho - max(qz, elev[i_a + di, j + dj]) > cut + PRUNE_SLACK:
                    continue
                ln = res if e < 2 else res * math.sqrt(2.0)
                ux = di * res / ln
                uy = dj * res / ln
                k = (elev[i_a + di, j + dj] - qz) / ln
                # clearance on the edge's vertical plane: w.X + c, w = (-k u, -1)
                wx, wy = -k * ux, -k * uy
                # in the wheel frame, scaled: uu = M L w, vv = M L n, n = (-uy, ux, 0)
                uu0 = R * (wx * e1x + wy * e1y - e1z)
                uu1 = R * (wx * e2x + wy * e2y)
                uu2 = W * (wx * ax + wy * ay - az)
                vv0 = R * (-uy * e1x + ux * e1y)
                vv1 = R * (-uy * e2x + ux * e2y)
                vv2 = W * (-uy * ax + ux * ay)
                vn = math.sqrt(vv0 * vv0 + vv1 * vv1 + vv2 * vv2)
                tau = (-uy * (qx - cx) + ux * (py - cy)) / vn
                if abs(tau) >= 1.0:
                    continue
                dot = (uu0 * vv0 + uu1 * vv1 + uu2 * vv2) / (vn * vn)
                p0, p1, p2 = uu0 - dot * vv0, uu1 - dot * vv1, uu2 - dot * vv2
                pn = math.sqrt(p0 * p0 + p1 * p1 + p2 * p2)
                if pn < 1e-15:
                    continue
                rt = math.sqrt(1.0 - tau * tau)
                x0 = R * (tau * vv0 / vn - rt * p0 / pn)
                x1 = R * (tau * vv1 / vn - rt * p1 / pn)
                x2 = W * (tau * vv2 / vn - rt * p2 / pn)
                X = cx + x0 * e1x + x1 * e2x + x2 * ax
                Y = cy + x0 * e1y + x1 * e2y + x2 * ay
                Z = cz + x0 * e1z + x2 * az
                along = ux * (X - qx) + uy * (Y - py)
                if 0.0 <= along <= ln:
                    g = wx * X + wy * Y - Z + k * (ux * qx + uy * py) - qz
                    if g < gb:
                        gb, bx, by, bz = g, X, Y, Z
                        cut = min(cut, gb)
            if i + 1 < nx and j + 1 < ny:  # the cell's two triangles
                h00, h10, h01, h11 = pz, elev[i + 1, j], elev[i, j + 1], elev[i + 1, j + 1]
                for lower in (True, False):
                    if lift - max(h10, h01, h00 if lower else h11) > cut + PRUNE_SLACK:
                        continue
                    if lower:
                        gx, gy, h0 = (h10 - h00) / res, (h01 - h00) / res, h00
                    else:
                        gx, gy, h0 = (h11 - h01) / res, (h11 - h10) / res, h01 + h10 - h11
                    X, Y, Z = _support(cx, cy, cz, e1x, e1y, e1z, e2x, e2y, ax, ay, az, R, W, gx, gy)
                    s = (X - px) / res
                    t = (Y - py) / res
                    if 0.0 <= s <= 1.0 and 0.0 <= t <= 1.0 and ((s + t <= 1.0) == lower):
                        g = -gx * X - gy * Y - Z + gx * px + gy * py - h0
                        if g < gb:
                            gb, bx, by, bz = g, X, Y, Z
                            cut = min(cut, gb)
    return gb, bx, by, bz


@njit(**INNER)
def _angle_gap(a, b):
    d = abs(a - b) % (2.0 * math.pi)
    return min(d, 2.0 * math.pi - d)


@njit(**INNER)
def _rim_clearance(elev, res, ox, oy, cx, cy, cz, ax, ay, az, radius, half_width, profile, rim, tread, fk,
                   cand):
    """The two lowest distinct local minima of the clearance of the wheel (centre C, unit
    axle a) over the terrain: ``cand[c] = (g, px, py, pz, dh/dx, dh/dy)``, c = 0 the
    lowest, the slopes those of the plane tangent to the wheel there; a missing second
    candidate gets g = +inf. ``rim`` holds (cos, sin) of the sampled rim angles, ``tread``
    the stations along the axle and their cross-section radii."""
    e1x = -az * ax
    e1y = -az * ay
    e1z = 1.0 - az * az
    n = math.sqrt(e1x * e1x + e1y * e1y + e1z * e1z)
    if n < 1e-9:  # axle vertical: any rim direction will do
        e1x, e1y, e1z = 1.0 - ax * ax, -ax * ay, -ax * az
        n = math.sqrt(e1x * e1x + e1y * e1y + e1z * e1z)
    e1x /= n
    e1y /= n
    e1z /= n
    e2x = ay * e1z - az * e1y
    e2y = az * e1x - ax * e1z
    ir2 = 1.0 / (radius * radius)
    iw2 = 1.0 / (half_width * half_width) if half_width > 0.0 else 0.0
    quad = e1z * e1z * ir2 + az * az * iw2
    wf = (cx, cy, cz, e1x, e1y, e1z, e2x, e2y, ax, ay, az, radius, half_width, profile, ir2, iw2,
          0.5 / quad if quad > 0.0 else 0.0)
    nk = rim.shape[1]
    ns = tread.shape[1]
    dphi = 2.0 * RIM_ARC / (nk - 1)
    ds = tread[0, 1] - tread[0, 0] if ns > 1 else 0.0
    ellipsoid = profile > 0.5 and half_width > 0.0
    # the nodes under the wheel: the lowest-clearance one, and the highest, which bounds
    # every sample's clearance from below (a sample that high above it is skipped)
    gv, xv, yv, hmax = _lowest_vertex(elev, res, ox, oy, wf, ellipsoid)
    fbest = gv
    kmin = nk
    kmax = -1
    for k in range(nk):
        c = rim[0, k]
        s = rim[1, k]
        for j in range(ns):
            sl = tread[0, j]
            rho = tread[1, j]
            bound = -(cz + sl * az + rho * c * e1z) - hmax
            if bound > fbest + RIM_REFINE_MARGIN:
                fk[k, j] = bound
                continue
            f = _surface_f(elev, res, ox, oy, wf, c, s, sl, rho)
            fk[k, j] = f
            fbest = min(fbest, f)
            kmin = min(kmin, k)
            kmax = k
    # the lowest sampled local minima of the (angle, station) grid within the margin, three
    # at most; only sampled angles can hold one (a skipped sample's bound stays above the margin)
    ks = (-1, -1, -1)
    js = (-1, -1, -1)
    fs = (np.inf, np.inf, np.inf)
    for k in range(kmin, kmax + 1):
        for j in range(ns):
            f = fk[k, j]
            if f > fbest + RIM_REFINE_MARGIN or f >= fs[2]:
                continue
            if (k > 0 and f > fk[k - 1, j]) or (k < nk - 1 and f > fk[k + 1, j]) or (
                    j > 0 and f > fk[k, j - 1]) or (j < ns - 1 and f > fk[k, j + 1]):
                continue  # not a sampled local minimum
            if f < fs[0]:
                ks, js, fs = (k, ks[0], ks[1]), (j, js[0], js[1]), (f, fs[0], fs[1])
            elif f < fs[1]:
                ks, js, fs = (ks[0], k, ks[1]), (js[0], j, js[1]), (fs[0], f, fs[1])
            else:
                ks, js, fs = (ks[0], ks[1], k), (js[0], js[1], j), (fs[0], fs[1], f)
    inv_r2 = 1.0 / (radius * radius)
    inv_w2 = 1.0 / (half_width * half_width) if ellipsoid else 0.0
    # the candidates: (g, phi, station, px, py, pz), lowest first (scalars: no array to allocate)
    g0, f0, s0, x0, y0, z0 = np.inf, np.inf, np.inf, np.inf, np.inf, np.inf
    g1, f1, s1, x1, y1, z1 = np.inf, np.inf, np.inf, np.inf, np.inf, np.inf
    edge = TREAD_TIP * half_width
    for mm in range(4):
        m = (mm + 3) % 4 if ellipsoid else mm  # an ellipsoid's exact minimum first
        z = 0.0
        if m < 3:
            k = ks[m]
            if k < 0:
                continue
            j = js[m]
            ck, sk = rim[0, k], rim[1, k]
            sl, rho = tread[0, j], tread[1, j]
            g = fk[k, j]
            if ellipsoid:
                if _angle_gap(-RIM_ARC + k * dphi, f0) < 2.0 * dphi and abs(sl - s0) < 2.0 * ds:
                    continue  # the exact minimum's own basin
                x = cx + sl * ax + rho * (ck * e1x + sk * e2x)
                y = cy + sl * ay + rho * (ck * e1y + sk * e2y)
                if g < g0 + REFINE_MARGIN:  # a second contact about to touch: refined
                    x, y, g = _refine_xy(elev, res, ox, oy, wf, x, y, g)
            else:
                # a flat tread: the rim angle, the station across the tread, the rim angle again
                t, gt = _golden(elev, res, ox, oy, wf, ck, sk, sl, rho, -dphi, dphi, 0.0)
                if gt >= g:
                    t = 0.0
                else:
                    g = gt
                if ns > 1:
                    c, s = _turn(ck, sk, t)
                    u, gu = _golden(elev, res, ox, oy, wf, c, s, sl, rho, max(sl - ds, -edge), min(sl + ds, edge),
                                    1.0)
                    if gu < g:
                        sl, rho, g = u, _tread_radius(wf, u), gu
                        t2, gt = _golden(elev, res, ox, oy, wf, ck, sk, sl, rho, t - 0.5 * dphi, t + 0.5 * dphi,
                                         0.0)
                        if gt < g:
                            t, g = t2, gt
                c, s = _turn(ck, sk, t)
                x = cx + sl * ax + rho * (c * e1x + s * e2x)
                y = cy + sl * ay + rho * (c * e1y + s * e2y)
        else:
            if not ellipsoid:
                continue
            g, x, y, z = _exact_min(elev, res, ox, oy, wf, gv, xv, yv)
        if ellipsoid and m < 3:
            # on the ground's face (a planar triangle) under the point the exact minimum is
            # the wheel's support point along that face's normal: a plane's contact exactly
            _, gx, gy = _height(elev, res, ox, oy, x, y)
            xs, ys, zs = _support(cx, cy, cz, e1x, e1y, e1z, e2x, e2y, ax, ay, az, radius, half_width, gx, gy)
            hs, _, _ = _height(elev, res, ox, oy, xs, ys)
            if -zs - hs <= g:
                x, y, g = xs, ys, -zs - hs
            z = _underside(wf, x, y)
            if math.isnan(z):  # the support point on the shadow's rim
                z = zs
        elif not ellipsoid:
            z = cz + sl * az + rho * c * e1z
        dx, dy, dz = x - cx, y - cy, z - cz
        phi = math.atan2(dx * e2x + dy * e2y, dx * e1x + dy * e1y + dz * e1z)
        sl = dx * ax + dy * ay + dz * az
        # keep the two lowest minima apart: two samples in angle or along the tread
        apart = _angle_gap(phi, f0) >= 2.0 * dphi or abs(sl - s0) >= 2.0 * ds
        if g < g0:
            if g0 < np.inf and apart:
                g1, f1, s1, x1, y1, z1 = g0, f0, s0, x0, y0, z0
            g0, f0, s0, x0, y0, z0 = g, phi, sl, x, y, z
            if g1 < np.inf and _angle_gap(f1, phi) < 2.0 * dphi and abs(s1 - sl) < 2.0 * ds:
                g1 = np.inf
        elif g < g1 and apart:
            g1, f1, s1, x1, y1, z1 = g, phi, sl, x, y, z
    for c in range(2):
        b = 1 if (c == 1 and g1 < np.inf) else 0
        if c == 1 and b == 0:  # no second candidate: the first's point, g = inf
            for i in range(1, 6):
                cand[1, i] = cand[0, i]
            cand[1, 0] = np.inf
            break
        px, py, pz = (x1, y1, z1) if b == 1 else (x0, y0, z0)
        h, hx, hy = _height(elev, res, ox, oy, px, py)
        # the contact normal is the wheel's surface normal: at the minimum it is the
        # terrain's where that is smooth, and on a crease (a rock rim, a step's top) or a
        # vertex, where the terrain has none, it is the normal of the contact
        dx, dy, dz = px - cx, py - cy, pz - cz
        u = dx * e1x + dy * e1y + dz * e1z
        v = dx * e2x + dy * e2y
        t = dx * ax + dy * ay + dz * az
        nx = inv_r2 * (u * e1x + v * e2x) + inv_w2 * t * ax
        ny = inv_r2 * (u * e1y + v * e2y) + inv_w2 * t * ay
        nz = inv_r2 * u * e1z + inv_w2 * t * az
        if nz > NORMAL_MIN_Z * math.sqrt(nx * nx + ny * ny + nz * nz):
            hx = nx / nz
            hy = ny / nz
        cand[c, 0] = -pz - h if b == c else np.inf
        cand[c, 1] = px
        cand[c, 2] = py
        cand[c, 3] = pz
        cand[c, 4] = hx
        cand[c, 5] = hy


# --- kinematics, clearances, Jacobian, CoM ----------------------------------------------


@njit(**INNER)
def _attitude(heading, pitch, roll, R):
    ch, sh = math.cos(heading), math.sin(heading)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cr, sr = math.cos(roll), math.sin(roll)
    R[0, 0] = ch * cp
    R[0, 1] = -sh * cr + ch * sp * sr
    R[0, 2] = sh * sr + ch * sp * cr
    R[1, 0] = sh * cp
    R[1, 1] = ch * cr + sh * sp * sr
    R[1, 2] = -ch * sr + sh * sp * cr
    R[2, 0] = -sp
    R[2, 1] = cp * sr
    R[2, 2] = cp * cr


@njit(**INNER)
def _evaluate(elev, res, ox, oy, x, y, heading, steer, geo, rim, tread, q, g, J, P, Cw, Aw, gradE, work, fk,
              cand, com):
    """Contact rows at q: clearances g (12: two rim candidates per wheel, rows 2i, 2i+1),
    their Jacobian J (12x6) and points P (12x3); wheel centres Cw and axles Aw (site frame);
    the CoM elevation E (returned), its gradient and the CoM (site frame)."""
    e, roll, pitch, r = q[0], q[1], q[2], q[3]
    R = work[0]
    Q = work[1]
    Gm = work[2]
    QG = work[3]
    S = work[4]
    L = work[5]
    _attitude(heading, pitch, roll, R)
    pz = -e
    rex, rey, rez = R[0, 0], R[1, 0], R[2, 0]  # R e_x: roll axis in the site frame
    pyx, pyy = -math.sin(heading), math.cos(heading)  # Rz e_y: pitch axis
    radius = geo[_G_RADIUS]
    half_width = geo[_G_HALF_WIDTH]
    profile = geo[_G_PROFILE]
    mass_total = geo[_G_MBODY]
    for s in range(2):
        mass_total += geo[_G_MROCK + s] + geo[_G_MBOG + s]

    # body CoM
    bx, by, bz = _mv(R, geo[_G_CBODY], geo[_G_CBODY + 1], geo[_G_CBODY + 2])
    mb = geo[_G_MBODY]
    Ez = mb * (pz + bz)
    Ex = mb * bx
    Ey = mb * by
    gE1 = mb * _lever(0.0, 0.0, -1.0, rex, rey, rez, bx, by, bz)
    gE2 = mb * _lever(0.0, 0.0, -1.0, pyx, pyy, 0.0, bx, by, bz)
    gE3 = 0.0
    gE4 = 0.0
    gE5 = 0.0

    for s in range(2):
        sign = 1.0 if s == 0 else -1.0
        rs = sign * r
        bs = q[4 + s]
        ux, uy, uz = geo[_G_U + 3 * s], geo[_G_U + 3 * s + 1], geo[_G_U + 3 * s + 2]
        vx, vy, vz = geo[_G_V + 3 * s], geo[_G_V + 3 * s + 1], geo[_G_V + 3 * s + 2]
        Px, Py, Pz = geo[_G_PIVOT + 3 * s], geo[_G_PIVOT + 3 * s + 1], geo[_G_PIVOT + 3 * s + 2]
        B0x, B0y, B0z = geo[_G_B0 + 3 * s], geo[_G_B0 + 3 * s + 1], geo[_G_B0 + 3 * s + 2]
        _axis_rot(ux, uy, uz, rs, Q)
        _axis_rot(vx, vy, vz, bs, Gm)
        _mm(Q, Gm, QG)
        tx, ty, tz = _mv(Q, B0x - Px, B0y - Py, B0z - Pz)
        Bx, By, Bz = Px + tx, Py + ty, Pz + tz  # bogie pivot, rover frame
        # rotation axes and pivots in the site frame
        rux, ruy, ruz = _mv(R, ux, uy, uz)
        qvx, qvy, qvz = _mv(Q, vx, vy, vz)
        rvx, rvy, rvz = _mv(R, qvx, qvy, qvz)
        spx, spy, spz = _mv(R, Px, Py, Pz)  # rocker pivot relative to p
        sbx, sby, sbz = _mv(R, Bx, By, Bz)  # bogie pivot relative to p

        # rocker subtree CoM
        cx, cy, cz = geo[_G_CROCK + 3 * s], geo[_G_CROCK + 3 * s + 1], geo[_G_CROCK + 3 * s + 2]
        tx, ty, tz = _mv(Q, cx - Px, cy - Py, cz - Pz)
        X = _mv(R, Px + tx, Py + ty, Pz + tz)
        m = geo[_G_MROCK + s]
        d = _subtree_terms(m, X, pz, rex, rey, rez, pyx, pyy, sign, rux, ruy, ruz, spx, spy, spz)
        Ez, Ex, Ey, gE1, gE2, gE3 = Ez + d[0], Ex + d[1], Ey + d[2], gE1 + d[3], gE2 + d[4], gE3 + d[5]
        # bogie subtree CoM
        cx, cy, cz = geo[_G_CBOG + 3 * s], geo[_G_CBOG + 3 * s + 1], geo[_G_CBOG + 3 * s + 2]
        tx, ty, tz = _mv(QG, cx - B0x, cy - B0y, cz - B0z)
        X = _mv(R, Bx + tx, By + ty, Bz + tz)
        m = geo[_G_MBOG + s]
        d = _subtree_terms(m, X, pz, rex, rey, rez, pyx, pyy, sign, rux, ruy, ruz, spx, spy, spz)
        Ez, Ex, Ey, gE1, gE2, gE3 = Ez + d[0], Ex + d[1], Ey + d[2], gE1 + d[3], gE2 + d[4], gE3 + d[5]
        gb = m * _lever(0.0, 0.0, -1.0, rvx, rvy, rvz, X[0] - sbx, X[1] - sby, X[2] - sbz)
        if s == 0:
            gE4 = gb
        else:
            gE5 = gb

        for k in range(3):
            i = 3 * s + k
            c0x, c0y, c0z = geo[_G_C0 + 3 * i], geo[_G_C0 + 3 * i + 1], geo[_G_C0 + 3 * i + 2]
            a0x, a0y, a0z = geo[_G_A0 + 3 * i], geo[_G_A0 + 3 * i + 1], geo[_G_A0 + 3 * i + 2]
            if k == 0:
                tx, ty, tz = _mv(Q, c0x - Px, c0y - Py, c0z - Pz)
                wcx, wcy, wcz = Px + tx, Py + ty, Pz + tz
                for a in range(3):
                    for b in range(3):
                        L[a, b] = Q[a, b]
            else:
                tx, ty, tz = _mv(QG, c0x - B0x, c0y - B0y, c0z - B0z)
                wcx, wcy, wcz = Bx + tx, By + ty, Bz + tz
                for a in range(3):
                    for b in range(3):
                        L[a, b] = QG[a, b]
            j = _STEER_OF_WHEEL[i]
            if j >= 0:
                _axis_rot(geo[_G_STEER + 3 * j], geo[_G_STEER + 3 * j + 1], geo[_G_STEER + 3 * j + 2],
                          steer[j], S)
                a0x, a0y, a0z = _mv(S, a0x, a0y, a0z)
            alx, aly, alz = _mv(L, a0x, a0y, a0z)
            ax, ay, az = _mv(R, alx, aly, alz)
            an = math.sqrt(ax * ax + ay * ay + az * az)
            ax /= an
            ay /= an
            az /= an
            wx, wy, wz = _mv(R, wcx, wcy, wcz)
            cxs, cys, czs = x + wx, y + wy, pz + wz
            Cw[i, 0], Cw[i, 1], Cw[i, 2] = cxs, cys, czs
            Aw[i, 0], Aw[i, 1], Aw[i, 2] = ax, ay, az
            _rim_clearance(elev, res, ox, oy, cxs, cys, czs, ax, ay, az, radius, half_width, profile, rim, tread,
                           fk, cand)
            for c in range(2):
                row = 2 * i + c
                qx, qy, qz, hx, hy = cand[c, 1], cand[c, 2], cand[c, 3], cand[c, 4], cand[c, 5]
                if cand[c, 0] == np.inf:  # no second candidate: an inert row far from the ground
                    g[row] = _FAR
                    qx, qy, qz, hx, hy = cand[0, 1], cand[0, 2], cand[0, 3], cand[0, 4], cand[0, 5]
                else:
                    g[row] = cand[c, 0]
                P[row, 0], P[row, 1], P[row, 2] = qx, qy, qz
                dx, dy, dz = qx - x, qy - y, qz - pz
                nx, ny, nz = -hx, -hy, -1.0
                J[row, 0] = 1.0
                J[row, 1] = _lever(nx, ny, nz, rex, rey, rez, dx, dy, dz)
                J[row, 2] = _lever(nx, ny, nz, pyx, pyy, 0.0, dx, dy, dz)
                J[row, 3] = sign * _lever(nx, ny, nz, rux, ruy, ruz, dx - spx, dy - spy, dz - spz)
                J[row, 4] = 0.0
                J[row, 5] = 0.0
                if k > 0:
                    J[row, 4 + s] = _lever(nx, ny, nz, rvx, rvy, rvz, dx - sbx, dy - sby, dz - sbz)

    inv = 1.0 / mass_total
    gradE[0] = 1.0
    gradE[1] = gE1 * inv
    gradE[2] = gE2 * inv
    gradE[3] = gE3 * inv
    gradE[4] = gE4 * inv
    gradE[5] = gE5 * inv
    com[0] = x + Ex * inv
    com[1] = y + Ey * inv
    com[2] = Ez * inv
    return -Ez * inv


# --- the LP: a dense simplex on 28 rows, 6 unknowns -------------------------------------


@njit(**INNER)
def _invert6(A, basis, Binv, T):
    """Binv = inverse of the 6x6 matrix whose rows are A[basis]; False if singular."""
    for i in range(6):
        for j in range(6):
            T[i, j] = A[basis[i], j]
            Binv[i, j] = 1.0 if i == j else 0.0
    for c in range(6):
        p = c
        best = abs(T[c, c])
        for i in range(c + 1, 6):
            if abs(T[i, c]) > best:
                best = abs(T[i, c])
                p = i
        if best < 1e-12:
            return False
        if p != c:
            for j in range(6):
                T[c, j], T[p, j] = T[p, j], T[c, j]
                Binv[c, j], Binv[p, j] = Binv[p, j], Binv[c, j]
        piv = 1.0 / T[c, c]
        for j in range(6):
            T[c, j] *= piv
            Binv[c, j] *= piv
        for i in range(6):
            if i != c:
                f = T[i, c]
                if f != 0.0:
                    for j in range(6):
                        T[i, j] -= f * T[c, j]
                        Binv[i, j] -= f * Binv[c, j]
    # Binv now inverts the row-stacked matrix M: M Binv = I, columns of Binv are the edges.
    return True


@njit(**INNER)
def _lp(A, b, f, basis, Binv, T, d, mu, lowest):
    """Solve min f.d s.t. A d >= b by the simplex method from `basis` (warm) or from a
    dual-feasible basis (cold: the contact row `lowest` and one trust bound per angle).
    Leaves d, mu (multipliers of the basis rows) and the basis; returns 0 optimal,
    1 infeasible, 2 unbounded, 3 no optimum within the pivot limit."""
    m = A.shape[0]
    ok = True
    for k in range(6):
        if basis[k] < 0 or basis[k] >= m:
            ok = False
    if ok:
        for k in range(6):
            for l in range(k + 1, 6):
                if basis[k] == basis[l]:
                    ok = False
    if ok:
        ok = _invert6(A, basis, Binv, T)
    cold = not ok
    dual_phase = False  # from a cold basis: dual feasible by construction, whatever rounding says
    for it in range(80):
        if cold:
            # the lowest wheel plus one trust bound per angle; mu >= 0 by construction
            basis[0] = lowest
            for k in range(1, 6):
                red = f[k] - f[0] / A[lowest, 0] * A[lowest, k]
                basis[k] = _R_TRUST + 2 * (k - 1) + (0 if red >= 0.0 else 1)
            if not _invert6(A, basis, Binv, T):
                return 1
            cold = False
            dual_phase = True
        # d = Binv b_B, mu = Binv^T f
        for i in range(6):
            s = 0.0
            for k in range(6):
                s += Binv[i, k] * b[basis[k]]
            d[i] = s
        for k in range(6):
            s = 0.0
            for i in range(6):
                s += Binv[i, k] * f[i]
            mu[k] = s
        # most violated row
        jmin = -1
        smin = -1e-11
        for j in range(m):
            inb = False
            for k in range(6):
                if basis[k] == j:
                    inb = True
            if inb:
                continue
            s = -b[j]
            for i in range(6):
                s += A[j, i] * d[i]
            if s < smin:
                smin = s
                jmin = j
        kmin = -1
        mmin = -1e-12
        for k in range(6):
            if mu[k] < mmin:
                mmin = mu[k]
                kmin = k
        bland = it > 40
        if jmin >= 0:
            if kmin >= 0 and not dual_phase:  # a warm basis neither primal nor dual feasible
                cold = True
                continue
            # dual simplex: row jmin enters; the leaving row keeps mu >= 0
            kout = -1
            best = np.inf
            for k in range(6):
                at = 0.0
                for i in range(6):
                    at += A[jmin, i] * Binv[i, k]
                if at > 1e-9:
                    ratio = max(mu[k], 0.0) / at
                    if ratio < best - 1e-15 or (bland and ratio <= best + 1e-15 and kout >= 0
                                                and basis[k] < basis[kout]):
                        best = ratio
                        kout = k
            if kout < 0:
                return 1
            basis[kout] = jmin
        elif kmin >= 0:
            # primal simplex: row kmin leaves along its edge t = Binv[:, kmin]
            if bland:
                for k in range(6):
                    if mu[k] < -1e-12 and basis[k] < basis[kmin]:
                        kmin = k
            jin = -1
            best = np.inf
            for j in range(m):
                inb = False
                for k in range(6):
                    if basis[k] == j:
                        inb = True
                if inb:
                    continue
                at = 0.0
                s = -b[j]
                for i in range(6):
                    at += A[j, i] * Binv[i, kmin]
                    s += A[j, i] * d[i]
                if at < -1e-9:
                    ratio = max(s, 0.0) / (-at)
                    if ratio < best - 1e-15:
                        best = ratio
                        jin = j
            if jin < 0:
                return 2
            basis[kmin] = jin
        else:
            return 0
        if not _invert6(A, basis, Binv, T):
            cold = True
    return 3


# --- the settling iteration --------------------------------------------------------------


@njit(**INNER)
def _amin(a):
    """Smallest element of a 1-D array, NaN if any is NaN, as ndarray.min (a loop: far
    cheaper to compile than numba's ndarray.min)."""
    m = a[0]
    for i in range(1, a.shape[0]):
        if a[i] < m or a[i] != a[i]:
            m = a[i]
            if m != m:
                return m
    return m


@njit(**INNER)
def _solve3(S, rhs):
    """x with S x = rhs (3 x 3) by Gaussian elimination with partial pivoting, the method
    of LAPACK's gesv, written out: numba's np.linalg.solve costs far more to compile
    than this whole solve. S and rhs are overwritten."""
    for c in range(3):
        p = c
        for r in range(c + 1, 3):
            if abs(S[r, c]) > abs(S[p, c]):
                p = r
        if p != c:
            for j in range(3):
                S[c, j], S[p, j] = S[p, j], S[c, j]
            rhs[c], rhs[p] = rhs[p], rhs[c]
        for r in range(c + 1, 3):
            f = S[r, c] / S[c, c]
            for j in range(c, 3):
                S[r, j] -= f * S[c, j]
            rhs[r] -= f * rhs[c]
    x2 = rhs[2] / S[2, 2]
    x1 = (rhs[1] - S[1, 2] * x2) / S[1, 1]
    x0 = (rhs[0] - S[0, 1] * x1 - S[0, 2] * x2) / S[0, 0]
    return x0, x1, x2


@njit(**INNER)
def _initial_guess(elev, res, ox, oy, x, y, heading, geo, footprint, q):
    """Cold start: a plane fitted to the ground under each nominal wheel (the highest point
    of its footprint, or under its centre), the rover parallel to it at ride height,
    suspension nominal."""
    ch, sh = math.cos(heading), math.sin(heading)
    radius = geo[_G_RADIUS]
    S = np.zeros((3, 3))
    rhs = np.zeros(3)
    ride = 0.0
    for i in range(6):
        c0x, c0y, c0z = geo[_G_C0 + 3 * i], geo[_G_C0 + 3 * i + 1], geo[_G_C0 + 3 * i + 2]
        ride = max(ride, c0z + radius)
        dx = ch * c0x - sh * c0y
        dy = sh * c0x + ch * c0y
        hmax = -np.inf
        for t in (-0.7, 0.0, 0.7):
            if footprint or t == 0.0:
                h, _, _ = _height(elev, res, ox, oy, x + dx + t * radius * ch, y + dy + t * radius * sh)
                hmax = max(hmax, h)
        v = (1.0, dx, dy)
        for a in range(3):
            rhs[a] += v[a] * hmax
            for b in range(3):
                S[a, b] += v[a] * v[b]
    a0, bx, by = _solve3(S, rhs)
    s_f = bx * ch + by * sh  # rise per metre forward
    s_r = -bx * sh + by * ch  # rise per metre to the right
    n = math.sqrt(1.0 + bx * bx + by * by)
    q[0] = a0 + ride * n
    q[1] = -math.asin(s_r / n)
    q[2] = math.atan(s_f)
    for k in range(3):
        lo, hi = geo[_G_BOUNDS + 2 * k], geo[_G_BOUNDS + 2 * k + 1]
        q[3 + k] = min(max(0.0, lo), hi)


@njit(**INNER)
def _settle_one(elev, res, ox, oy, x, y, heading, steer, geo, rim, tread, q0, basis, start, out):
    """One settle from q0 and `basis` (start 0, warm) or from an initial guess (start 1:
    footprint plane, 2: centre plane); writes `out` (layout _O_*) and leaves the final
    basis in `basis`."""
    warm = start == 0
    fk = np.empty((rim.shape[1], tread.shape[1]))
    cand = np.empty((2, 6))
    com = np.empty(3)
    comt = np.empty(3)
    work = np.empty((6, 3, 3))
    q = np.empty(6)
    qt = np.empty(6)
    g = np.empty(_N_CONTACT)
    gt = np.empty(_N_CONTACT)
    J = np.empty((_N_CONTACT, 6))
    Jt = np.empty((_N_CONTACT, 6))
    P = np.empty((_N_CONTACT, 3))
    Pt = np.empty((_N_CONTACT, 3))
    Cw = np.empty((6, 3))
    Ct = np.empty((6, 3))
    Aw = np.empty((6, 3))
    At = np.empty((6, 3))
    gE = np.empty(6)
    gEt = np.empty(6)
    A = np.zeros((_N_ROWS, 6))
    b = np.empty(_N_ROWS)
    d = np.empty(6)
    mu = np.zeros(6)
    Binv = np.empty((6, 6))
    T = np.empty((6, 6))
    delta = np.empty(5)
    for k in range(5):
        delta[k] = TRUST_MAX[k]
    lo = np.empty(3)
    hi = np.empty(3)
    for k in range(3):
        lo[k] = geo[_G_BOUNDS + 2 * k]
        hi[k] = geo[_G_BOUNDS + 2 * k + 1]

    if warm:
        for k in range(6):
            q[k] = q0[k]
        for k in range(3):
            q[3 + k] = min(max(q[3 + k], lo[k]), hi[k])
    else:
        _initial_guess(elev, res, ox, oy, x, y, heading, geo, start == 1, q)
        for k in range(6):
            basis[k] = -1
    E = _evaluate(elev, res, ox, oy, x, y, heading, steer, geo, rim, tread, q, g, J, P, Cw, Aw, gE, work, fk,
                  cand, com)
    if not warm:  # drop (or lift) the guess until the lowest rim touches: a feasible start
        q[0] -= _amin(g)
        E = _evaluate(elev, res, ox, oy, x, y, heading, steer, geo, rim, tread, q, g, J, P, Cw, Aw, gE,
                      work, fk, cand, com)
    # the rows that do not change with q
    for k in range(3):
        A[_R_STOP + 2 * k, 3 + k] = 1.0
        A[_R_STOP + 1 + 2 * k, 3 + k] = -1.0
    for k in range(5):
        A[_R_TRUST + 2 * k, 1 + k] = 1.0
        A[_R_TRUST + 1 + 2 * k, 1 + k] = -1.0

    rho = 1.0
    iters = 0
    converged = False
    res_active = np.inf
    for it in range(MAX_ITER + 1):
        lowest = 0
        for i in range(_N_CONTACT):
            for j in range(6):
                A[i, j] = J[i, j]
            b[i] = -g[i]
            if g[i] < g[lowest]:
                lowest = i
        for k in range(3):
            b[_R_STOP + 2 * k] = lo[k] - q[3 + k]
            b[_R_STOP + 1 + 2 * k] = q[3 + k] - hi[k]
        for k in range(5):
            b[_R_TRUST + 2 * k] = -delta[k]
            b[_R_TRUST + 1 + 2 * k] = -delta[k]
        # int64, not the literal 0 numba would first type `lowest = 0` as (a second compile of _lp)
        status = _lp(A, b, gE, basis, Binv, T, d, mu, np.int64(lowest))
        if status != 0:
            break
        mumax = 0.0
        res_active = 0.0
        trust_mu = 0.0
        for k in range(6):
            if basis[k] < _N_CONTACT:
                mumax = max(mumax, mu[k])
                res_active = max(res_active, abs(g[basis[k]]))
            elif basis[k] >= _R_TRUST:
                trust_mu = max(trust_mu, abs(mu[k]))
        rho = max(rho, 1.5 * mumax + 0.01)
        viol = 0.0
        for i in range(_N_CONTACT):
            viol += max(0.0, -g[i])
        fd = 0.0
        step = 0.0
        for k in range(6):
            fd += gE[k] * d[k]
            step = max(step, abs(d[k]))
        pred = rho * viol - fd
        pen = max(0.0, -_amin(g))
        if res_active <= RESIDUAL_TOL and pen <= RESIDUAL_TOL and trust_mu <= TRUST_MU_TOL and (
                step <= STEP_TOL or pred <= DECREASE_TOL):
            converged = True
            break
        if it == MAX_ITER:
            break
        # backtracking line search on phi = E + rho * sum(max(0, -g))
        phi0 = E + rho * viol
        alpha = 1.0
        Et = E
        for ls in range(MAX_BACKTRACK):
            for k in range(6):
                qt[k] = q[k] + alpha * d[k]
            Et = _evaluate(elev, res, ox, oy, x, y, heading, steer, geo, rim, tread, qt, gt, Jt, Pt, Ct, At,
                           gEt, work, fk, cand, comt)
            vt = 0.0
            for i in range(_N_CONTACT):
                vt += max(0.0, -gt[i])
            if Et + rho * vt <= phi0 - 1e-4 * alpha * max(pred, 0.0):
                break
            alpha *= 0.5
        q, qt = qt, q
        g, gt = gt, g
        J, Jt = Jt, J
        P, Pt = Pt, P
        Cw, Ct = Ct, Cw
        Aw, At = At, Aw
        gE, gEt = gEt, gE
        com, comt = comt, com
        E = Et
        iters += 1
        if alpha < 1.0:
            dang = 0.0
            for k in range(5):
                dang = max(dang, abs(d[1 + k]))
            for k in range(5):
                delta[k] = max(min(delta[k], alpha * dang), 1e-9)
        else:
            for k in range(5):
                delta[k] = min(2.0 * delta[k], TRUST_MAX[k])
        if not (abs(q[1]) <= MAX_TILT and abs(q[2]) <= MAX_TILT and math.isfinite(E)):
            break  # tipped over (or diverged): no resting pose on the wheels

    pen = max(0.0, -_amin(g))
    for k in range(6):
        out[_O_Q + k] = q[k]
        out[_O_MU + k] = 0.0
        lower = 2 * k if g[2 * k] <= g[2 * k + 1] else 2 * k + 1
        out[_O_G + k] = g[lower]
        for a in range(3):
            out[_O_P + 3 * k + a] = P[lower, a]
            out[_O_C + 3 * k + a] = Cw[k, a]
            out[_O_A + 3 * k + a] = Aw[k, a]
    if converged:
        for k in range(6):
            if basis[k] < _N_CONTACT:
                out[_O_MU + basis[k] // 2] += mu[k]
    exotic = False
    for k in range(6):
        if basis[k] >= _R_STOP and basis[k] < _R_TRUST:
            exotic = True
        if out[_O_MU + k] <= 0.0 and out[_O_G + k] > CONTACT_TOL:
            exotic = True
    out[_O_ITER] = iters
    out[_O_CONV] = 1.0 if converged else 0.0
    out[_O_RES] = max(res_active, pen)
    for a in range(3):
        out[_O_COM + a] = com[a]
    out[_O_EXOTIC] = 1.0 if exotic else 0.0


@njit(**INNER)
def _finish(elev, res, ox, oy, x, y, geo, out):
    """The derived fields of a settled row: position, rocker pair, loads in newtons,
    contact and stop flags, off-map flag."""
    mass = geo[_G_MBODY] + geo[_G_MROCK] + geo[_G_MROCK + 1] + geo[_G_MBOG] + geo[_G_MBOG + 1]
    r = out[_O_Q + 3]
    out[_O_POS] = x
    out[_O_POS + 1] = y
    out[_O_POS + 2] = -out[_O_Q]
    out[_O_ROCKER] = r
    out[_O_ROCKER + 1] = -r
    lifted = 0
    for i in range(6):
        out[_O_MU + i] *= mass * MARS_GRAVITY
        touching = out[_O_MU + i] > 0.0 or out[_O_G + i] <= CONTACT_TOL
        out[_O_CONTACT + i] = 1.0 if touching else 0.0
        if not touching:
            lifted |= 1 << i
    angles = (r, -r, out[_O_Q + 4], out[_O_Q + 5])
    stops = (geo[_G_RRANGE], geo[_G_RRANGE + 1], geo[_G_RRANGE + 2], geo[_G_RRANGE + 3],
             geo[_G_BOUNDS + 2], geo[_G_BOUNDS + 3], geo[_G_BOUNDS + 4], geo[_G_BOUNDS + 5])
    limits = 0
    for j in range(4):
        at = angles[j] <= stops[2 * j] + STOP_TOL or angles[j] >= stops[2 * j + 1] - STOP_TOL
        out[_O_LIMITS + j] = 1.0 if at else 0.0
        if at:
            limits |= 1 << j
    nx, ny = elev.shape
    x1 = ox + (nx - 1) * res
    y1 = oy + (ny - 1) * res
    radius = geo[_G_RADIUS]
    off = False
    for i in range(6):
        cx, cy = out[_O_C + 3 * i], out[_O_C + 3 * i + 1]
        if cx - radius < ox or cx + radius > x1 or cy - radius < oy or cy + radius > y1:
            off = True
    out[_O_OFFMAP] = 1.0 if off else 0.0
    out[_O_LIFTED_MASK] = lifted
    out[_O_LIMITS_MASK] = limits


@njit(cache=True)
def _settle_path_kernel(elev, res, ox, oy, steers, geo, rim, tread, q0, basis0, warm0, out, bases):
    """Settle every pose of a path, each warm-started from the one before (the first from
    q0 and basis0 if warm0); the start is extrapolated from the two before (secant
    predictor) while the active set holds. ``out`` holds the poses' rows (layout _O_*,
    flat: row k at ``k * _O_SIZE``), each coming in with its pose (x, y at _O_POS,
    _O_POS + 1, the heading at _O_HEADING) and leaving settled; ``bases`` (flat, six a
    pose) gets the final bases; it may be basis0 itself for a path of one pose.
    ``settle()`` is such a path: this is the settle tree's one compiled entry point.

    Each pose gets the global search: a cold settle tries both initial guesses; a warm
    one whose result lifts a wheel, reaches a stop or fails may sit in a higher local
    minimum, so it tries both cold starts too. The converged result with the lowest
    centre of mass wins. (The search is written here, not in a function of its own:
    every compiled function re-optimises all it calls when it is first compiled, and
    one level less is seconds less on the first run.)"""
    q = q0.copy()
    qprev = q0.copy()
    qs = np.empty(6)
    basis = basis0.copy()
    alt = np.empty(_O_SIZE)
    alt_basis = np.empty(6, dtype=np.int64)
    warm = warm0
    have_prev = False
    n = out.shape[0] // _O_SIZE
    for k in range(n):
        row = out[k * _O_SIZE:(k + 1) * _O_SIZE]
        x, y, heading = row[_O_POS], row[_O_POS + 1], row[_O_HEADING]
        steer = steers[k]
        for i in range(6):
            qs[i] = q[i]
        if warm and have_prev:
            b1 = (k - 1) * _O_SIZE + _O_POS  # the poses before, settled: x, y kept in place
            b2 = b1 - _O_SIZE
            d0 = math.hypot(x - out[b1], y - out[b1 + 1])
            d1 = math.hypot(out[b1] - out[b2], out[b1 + 1] - out[b2 + 1]) if k >= 2 else 0.0
            if d1 > 0.0:
                ratio = min(d0 / d1, 2.0)
                for i in range(6):
                    qs[i] = q[i] + ratio * (q[i] - qprev[i])
        _settle_one(elev, res, ox, oy, x, y, heading, steer, geo, rim, tread, qs, basis, 0 if warm else 1, row)
        if not (warm and row[_O_CONV] > 0.5 and row[_O_EXOTIC] < 0.5):
            spent = row[_O_ITER]
            for start in range(1 if warm else 2, 3):
                _settle_one(elev, res, ox, oy, x, y, heading, steer, geo, rim, tread, qs, alt_basis, start, alt)
                spent += alt[_O_ITER]
                better = False
                if alt[_O_CONV] > 0.5:
                    better = row[_O_CONV] < 0.5 or alt[_O_COM + 2] > row[_O_COM + 2] + 1e-7  # z down: lower CoM
                elif row[_O_CONV] < 0.5:
                    better = alt[_O_RES] < row[_O_RES]
                if better:  # element loops: a slice copy makes numba compile its shape-error message formatting
                    for i in range(row.shape[0]):
                        row[i] = alt[i]
                    for i in range(6):
                        basis[i] = alt_basis[i]
            row[_O_ITER] = spent
        _finish(elev, res, ox, oy, x, y, geo, row)
        row[_O_HEADING] = heading
        same = row[_O_CONV] > 0.5 and warm and k >= 1
        for i in range(6):
            if same and basis[i] != bases[6 * (k - 1) + i]:
                same = False
            bases[6 * k + i] = basis[i]
        ok = row[_O_CONV] > 0.5
        for i in range(6):
            qprev[i] = q[i]
            q[i] = row[_O_Q + i]
        have_prev = same
        warm = ok


# --- Python API ---------------------------------------------------------------------------


@dataclass(frozen=True)
class SettleResult:
    """The rover at rest on the terrain (site frame, m, rad; per-wheel arrays in the order
    of :data:`constants.WHEELS`: LF, LM, LR, RF, RM, RR)."""

    position: np.ndarray  # (3,) rover-frame origin; position[2] = -elevation
    heading: float
    pitch: float
    roll: float
    rocker: np.ndarray  # (left, right), right = -left (the differential)
    bogie: np.ndarray  # (left, right)
    wheel_centers: np.ndarray  # (6, 3)
    wheel_axes: np.ndarray  # (6, 3) unit axles
    in_contact: np.ndarray  # (6,) bool: loaded, or within CONTACT_TOL of the ground
    contact_points: np.ndarray  # (6, 3) lowest rim point of each wheel
    clearance: np.ndarray  # (6,) rim-to-ground clearance, m (negative = penetration)
    loads: np.ndarray  # (6,) vertical static contact force, N (sum = weight)
    converged: bool
    iterations: int
    residual: float  # max |clearance| over the active contacts (and any penetration), m
    limits_active: tuple  # suspension joints at a bumper stop, e.g. ("bogie_left",)
    lifted: tuple  # wheels off the ground, e.g. ("lm",)
    steer: np.ndarray  # (4,) corner steering angles, order constants.CORNER_WHEELS
    off_map: bool  # a wheel footprint leaves the terrain: its queries were clamped to the edge
    rover: str
    coordinates: np.ndarray  # (6,) q = (elevation, roll, pitch, rocker, bogie_l, bogie_r)
    center_of_mass: np.ndarray  # (3,) site frame
    basis: np.ndarray  # (6,) the solver's final working set (LP rows): the warm-start state

    @property
    def elevation(self) -> float:
        """Elevation (up) of the rover-frame origin, m."""
        return -float(self.position[2])

    @property
    def attitude(self) -> np.ndarray:
        """R_site_rover = Rz(heading) Ry(pitch) Rx(roll)."""
        from rehearsal.model.frames import rotation_from_euler

        return rotation_from_euler(self.heading, self.pitch, self.roll)


@dataclass(frozen=True)
class SettlePath:
    """:func:`settle_path` results, one row per pose (same fields as :class:`SettleResult`,
    with ``limits_active`` an (n, 4) bool array over ``LIMIT_JOINTS`` and ``lifted`` the
    complement of ``in_contact``)."""

    position: np.ndarray  # (n, 3)
    heading: np.ndarray
    pitch: np.ndarray
    roll: np.ndarray
    rocker: np.ndarray  # (n, 2)
    bogie: np.ndarray  # (n, 2)
    wheel_centers: np.ndarray  # (n, 6, 3)
    wheel_axes: np.ndarray  # (n, 6, 3)
    in_contact: np.ndarray  # (n, 6)
    contact_points: np.ndarray  # (n, 6, 3)
    clearance: np.ndarray  # (n, 6)
    loads: np.ndarray  # (n, 6)
    converged: np.ndarray  # (n,)
    iterations: np.ndarray  # (n,)
    residual: np.ndarray  # (n,)
    limits_active: np.ndarray  # (n, 4) over LIMIT_JOINTS
    steer: np.ndarray  # (n, 4)
    off_map: np.ndarray  # (n,)
    rover: str
    coordinates: np.ndarray  # (n, 6)
    center_of_mass: np.ndarray  # (n, 3)
    basis: np.ndarray  # (n, 6)

    def __len__(self) -> int:
        return int(self.heading.shape[0])

    @property
    def lifted(self) -> np.ndarray:
        return ~self.in_contact

    def __getitem__(self, k: int) -> SettleResult:
        """Pose k as a SettleResult (usable as ``initial=`` of a later settle)."""
        lim = tuple(n for n, a in zip(LIMIT_JOINTS, self.limits_active[k]) if a)
        return SettleResult(
            position=self.position[k], heading=float(self.heading[k]), pitch=float(self.pitch[k]),
            roll=float(self.roll[k]), rocker=self.rocker[k], bogie=self.bogie[k],
            wheel_centers=self.wheel_centers[k], wheel_axes=self.wheel_axes[k], in_contact=self.in_contact[k],
            contact_points=self.contact_points[k], clearance=self.clearance[k], loads=self.loads[k],
            converged=bool(self.converged[k]), iterations=int(self.iterations[k]),
            residual=float(self.residual[k]), limits_active=lim,
            lifted=tuple(w for w, c in zip(C.WHEELS, self.in_contact[k]) if not c), steer=self.steer[k],
            off_map=bool(self.off_map[k]), rover=self.rover, coordinates=self.coordinates[k],
            center_of_mass=self.center_of_mass[k], basis=self.basis[k])


_PACKED: dict[tuple, tuple[RoverGeometry, np.ndarray]] = {}
_TRIG: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}
_NO_STEER = np.zeros((1, 4))  # writable like every kernel argument but the terrain: one specialisation
_NO_STEER_VIEW = _NO_STEER[0]  # what results show of it: read-only
_NO_STEER_VIEW.setflags(write=False)
#: bit masks of the kernel -> names
_LIFTED_NAMES = tuple(tuple(w for i, w in enumerate(C.WHEELS) if m >> i & 1) for m in range(64))
_LIMIT_NAMES = tuple(tuple(n for j, n in enumerate(LIMIT_JOINTS) if m >> j & 1) for m in range(16))
#: lifted-wheel bit mask -> the read-only in_contact array (shared: results never write it)
_IN_CONTACT = tuple(np.array([not (m >> i & 1) for i in range(6)]) for m in range(64))
for _a in _IN_CONTACT:
    _a.setflags(write=False)


def _rover(rover) -> RoverGeometry:
    if rover is None:
        return load_rover(C.DEFAULT_ROVER)
    if isinstance(rover, RoverGeometry):
        return rover
    if isinstance(rover, str):
        return load_rover(rover)
    raise ArgumentError(f"rover must be a name or a RoverGeometry, got {type(rover).__name__}")


def _pack_rover(rv: RoverGeometry, idd=None) -> np.ndarray:
    """The rover as the flat float array the kernels read (layout _G_*), its body CoM with
    the IDD at `idd` (5 joint angles; None: the stow pose)."""
    hit = _PACKED.get((id(rv), idd) if idd is None or type(idd) is tuple else None)
    if hit is not None and hit[0] is rv:
        return hit[1]
    if idd is not None:
        try:
            q = tuple(float(v) for v in np.asarray(idd, dtype=float).ravel())
        except (TypeError, ValueError):
            raise ArgumentError(f"idd must be {len(C.IDD_JOINTS)} joint angles (rad), got {idd!r}") from None
        if len(q) != len(C.IDD_JOINTS) or np.shape(idd) != (len(C.IDD_JOINTS),) or not all(map(math.isfinite, q)):
            raise ArgumentError(f"idd must be {len(C.IDD_JOINTS)} finite joint angles (rad), got {idd!r}")
        hit = _PACKED.get((id(rv), q))
        if hit is not None and hit[0] is rv:
            return hit[1]
    else:
        q = None
    mass_body, com_body = body_com_with_arm(rv.name, STOW if q is None else q)

    def unit(a):
        a = np.asarray(a, float)
        return a / np.linalg.norm(a, axis=-1, keepdims=True)

    geo = np.zeros(_G_SIZE)
    geo[_G_RADIUS] = rv.wheel_radius
    geo[_G_C0:_G_C0 + 18] = np.asarray(rv.wheel_centers, float).ravel()
    geo[_G_A0:_G_A0 + 18] = unit(rv.wheel_axles).ravel()
    geo[_G_PIVOT:_G_PIVOT + 6] = np.asarray(rv.rocker_pivots, float).ravel()
    geo[_G_U:_G_U + 6] = unit(rv.rocker_axes).ravel()
    geo[_G_B0:_G_B0 + 6] = np.asarray(rv.bogie_pivots, float).ravel()
    geo[_G_V:_G_V + 6] = unit(rv.bogie_axes).ravel()
    geo[_G_STEER:_G_STEER + 12] = unit(rv.steer_axes).ravel()
    # the arm's links move the body CoM; RoverGeometry's is the arm at zero
    if not math.isclose(mass_body, rv.mass_body, rel_tol=1e-9):
        raise ArgumentError(f"rover {rv.name}: body mass {rv.mass_body} kg differs from its MJCF's {mass_body} kg")
    geo[_G_MBODY] = rv.mass_body
    geo[_G_CBODY:_G_CBODY + 3] = com_body + (rv.com_body - body_com_with_arm(rv.name, (0.0,) * 5)[1])
    geo[_G_MROCK:_G_MROCK + 2] = rv.mass_rocker
    geo[_G_CROCK:_G_CROCK + 6] = np.asarray(rv.com_rocker, float).ravel()
    geo[_G_MBOG:_G_MBOG + 2] = rv.mass_bogie
    geo[_G_CBOG:_G_CBOG + 6] = np.asarray(rv.com_bogie, float).ravel()
    rr, br = np.asarray(rv.rocker_range, float), np.asarray(rv.bogie_range, float)
    # the differential: left = r within its stops, right = -r within its stops
    geo[_G_BOUNDS:_G_BOUNDS + 6] = [max(rr[0, 0], -rr[1, 1]), min(rr[0, 1], -rr[1, 0]),
                                    br[0, 0], br[0, 1], br[1, 0], br[1, 1]]
    geo[_G_RRANGE:_G_RRANGE + 4] = rr.ravel()
    geo[_G_HALF_WIDTH] = 0.5 * rv.wheel_width
    geo[_G_PROFILE] = 1.0 if _profile(rv) else 0.0
    if not geo[_G_BOUNDS] <= 0.0 <= geo[_G_BOUNDS + 1]:
        raise ArgumentError(f"rover {rv.name}: the rocker stops leave no common range for the differential")
    if len(_PACKED) > 256:  # arm poses of a long sequence: keep the cache bounded
        _PACKED.clear()
    _PACKED[(id(rv), q)] = (rv, geo)
    return geo


def rim_samples(radius: float, resolution: float) -> int:
    """Rim samples per wheel over the sampled arc (2 RIM_ARC): spacing along the rim at
    most half a terrain cell."""
    n = math.ceil(2.0 * RIM_ARC * radius / (0.5 * resolution)) + 1
    return int(min(max(n, RIM_MIN_SAMPLES), RIM_MAX_SAMPLES))


def tread_stations(half_width: float, resolution: float) -> int:
    """Stations across the tread: odd, at most one terrain cell apart (1 for a disk)."""
    if half_width <= 0.0:
        return 1
    n = 2 * math.ceil(TREAD_EDGE * half_width / resolution) + 1
    return int(min(max(n, TREAD_MIN_STATIONS), TREAD_MAX_STATIONS))


def _rim_tables(rv: RoverGeometry, resolution: float) -> tuple[np.ndarray, np.ndarray]:
    """The kernels' wheel sampling for a rover (:func:`rim_tables`)."""
    return rim_tables(rv.wheel_radius, rv.wheel_width, _profile(rv), resolution)


def rim_tables(radius: float, width: float, ellipsoid: bool, resolution: float) -> tuple[np.ndarray, np.ndarray]:
    """The rim-contact kernel's wheel sampling: (cos, sin) of the rim angles, and the tread
    stations with their cross-section radii (an ellipsoid tread, or a flat one)."""
    key = (float(radius), float(width), bool(ellipsoid), float(resolution))
    hit = _TRIG.get(key)
    if hit is None:
        nk = rim_samples(radius, resolution)
        phi = np.linspace(-RIM_ARC, RIM_ARC, nk)
        hw = 0.5 * width
        sl = np.linspace(-TREAD_EDGE * hw, TREAD_EDGE * hw, tread_stations(hw, resolution))
        rho = radius * (np.sqrt(1.0 - (sl / hw) ** 2) if ellipsoid and hw > 0.0 else np.ones_like(sl))
        hit = _TRIG[key] = (np.ascontiguousarray([np.cos(phi), np.sin(phi)]), np.ascontiguousarray([sl, rho]))
    return hit


def _profile(rv: RoverGeometry) -> bool:
    """True for an ellipsoid tread (the MJCF's), False for a flat one."""
    if rv.wheel_profile not in ("ellipsoid", "cylinder"):
        raise ArgumentError(f"rover {rv.name}: wheel_profile must be 'ellipsoid' or 'cylinder', "
                            f"got {rv.wheel_profile!r}")
    return rv.wheel_profile == "ellipsoid"


def _terrain(terrain) -> Terrain:
    if isinstance(terrain, Terrain):
        return terrain
    return Terrain.load(terrain)


def _steer_array(steer, n: int | None = None) -> np.ndarray:
    if steer is None and n is None:
        return _NO_STEER
    s = np.zeros(4) if steer is None else np.asarray(steer, dtype=float)
    if n is None:
        if s.shape != (4,):
            raise ArgumentError(f"steer must be 4 corner angles (lf, rf, lr, rr), got shape {s.shape}")
    else:
        if s.shape == (4,):
            s = np.broadcast_to(s, (n, 4))
        if s.shape != (n, 4):
            raise ArgumentError(f"steer must be (4,) or ({n}, 4), got shape {s.shape}")
    if not np.all(np.isfinite(s)):
        raise ArgumentError("steer angles must be finite")
    return np.array(s, dtype=float, order="C")  # a copy the result may keep; C: a broadcast copies to F


def _warm(initial) -> tuple[np.ndarray, np.ndarray, bool]:
    if initial is None:
        return np.zeros(6), np.full(6, -1, dtype=np.int64), False
    if not isinstance(initial, SettleResult):
        raise ArgumentError(f"initial must be a SettleResult, got {type(initial).__name__}")
    q, basis = initial.coordinates, initial.basis
    if type(q) is np.ndarray and q.dtype is _F8 and q.shape == (6,):
        # a settle() result's own arrays (the usual warm start): one list instead of six numpy scalars
        q0, q1, q2, q3, q4, q5 = q.tolist()
        finite = math.isfinite(q0 + q1 + q2 + q3 + q4 + q5)
    else:
        q = np.asarray(q, dtype=float)
        finite = q.shape == (6,) and math.isfinite(q[0] + q[1] + q[2] + q[3] + q[4] + q[5])
    if not finite:
        return np.zeros(6), np.full(6, -1, dtype=np.int64), False
    # writable copies, the kernel's one specialisation (the result's arrays are read-only)
    if type(basis) is np.ndarray and basis.dtype is _I8:
        return q.copy(), basis.copy(), True
    return q.copy(), np.array(basis, dtype=np.int64), True


_F8 = np.dtype(np.float64)
_I8 = np.dtype(np.int64)


class _Prepared:
    """What settle() hands the kernel for one (terrain, rover, idd): the last call's,
    reused while the next call names the same objects (a drive settles pose after pose
    on one terrain). Terrains are frozen, so their arrays cannot change under it."""

    __slots__ = ("args", "entry", "rover", "rv", "terrain")

    def __init__(self, terrain: Terrain, rover, idd):
        rv = _rover(rover)
        geo = _pack_rover(rv, idd)
        rim, tread = _rim_tables(rv, terrain.resolution)
        elev, res, ox, oy = terrain.kernel_args
        self.terrain, self.rover, self.rv = terrain, rover, rv
        self.args = (elev, res, ox, oy, geo, rim, tread)
        self.entry = None  # the compiled kernel's entry point, once the dispatcher has chosen it


_LAST: list = [None]


def _prepared(terrain: Terrain, rover, idd) -> _Prepared | None:
    """The cached kernel arguments when the call has the last call's terrain and rover and
    the stowed arm; None otherwise (the general path)."""
    hit = _LAST[0]
    if idd is None and hit is not None and hit.terrain is terrain and hit.rover is rover:
        return hit
    if idd is not None or not (rover is None or type(rover) is str or isinstance(rover, RoverGeometry)):
        return None
    hit = _LAST[0] = _Prepared(terrain, rover, None)
    return hit


def _kernel_entry(args) -> object:
    """The compiled specialisation of `_settle_path_kernel` for these argument types:
    calling it skips the dispatcher's per-call type matching (arguments of fixed types only)."""
    sig = tuple(_settle_path_kernel.typeof_pyval(a) for a in args)
    cres = _settle_path_kernel.overloads.get(sig)
    return None if cres is None else cres.entry_point


def settle(terrain, x: float, y: float, heading: float, *, rover=None, initial=None, steer=None,
           idd=None) -> SettleResult:
    """Settle the rover with its rover-frame origin above site (x, y) at `heading` (rad).

    `rover` is a name or a :class:`RoverGeometry` (default Opportunity); `initial` a
    previous :class:`SettleResult` to warm-start from (a nearby pose); `steer` the four
    corner steering angles (lf, rf, lr, rr; default 0); `idd` the five IDD joint angles
    the centre of mass is taken with (default the stow pose, ``arm.STOW``). See the
    module docstring for the equations. Never raises for hard terrain: check ``converged``.
    """
    x, y, heading = float(x), float(y), float(heading)
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(heading)):
        raise ArgumentError(f"settle needs a finite pose, got x={x}, y={y}, heading={heading}")
    if not isinstance(terrain, Terrain):
        terrain = _terrain(terrain)
    prep = _prepared(terrain, rover, idd)
    if prep is None:
        rv = _rover(rover)
        geo = _pack_rover(rv, idd)
        rim, tread = _rim_tables(rv, terrain.resolution)
        elev, res, ox, oy = terrain.kernel_args
    else:
        rv = prep.rv
        elev, res, ox, oy, geo, rim, tread = prep.args
    st = _steer_array(steer)
    q0, basis, warm = _warm(initial)
    out = np.empty(_O_SIZE)
    out[_O_POS] = x
    out[_O_POS + 1] = y
    out[_O_HEADING] = heading
    # settle_path's kernel with a path of one pose (the one compiled entry point); the
    # final basis replaces the start's in `basis`, the kernel's own copy
    args = (elev, res, ox, oy, _NO_STEER if st is _NO_STEER else st.reshape(1, 4), geo, rim, tread, q0, basis, warm,
            out, basis)
    if prep is not None and st is _NO_STEER:  # every argument of a type fixed by the cache
        if prep.entry is None:
            _settle_path_kernel(*args)
            prep.entry = _kernel_entry(args) or _settle_path_kernel
        else:
            prep.entry(*args)
    else:
        _settle_path_kernel(*args)
    out.setflags(write=False)
    basis.setflags(write=False)
    if st is _NO_STEER:
        st = _NO_STEER_VIEW
    else:
        st = st.view()
        st.setflags(write=False)
    # one reshape of the three per-wheel blocks (P, C, A lie side by side) instead of three
    per_wheel = out[_O_P:_O_A + 18].reshape(3, 6, 3)
    sc = out[_O_ITER:_O_SIZE].tolist()  # the scalars at once: Python numbers, no numpy scalar each
    lifted = int(sc[_O_LIFTED_MASK - _O_ITER])
    # made as the dataclass's __init__ makes it, without its frozen per-field object.__setattr__
    r = object.__new__(SettleResult)
    r.__dict__.update(
        position=out[_O_POS:_O_POS + 3], heading=heading, pitch=float(out[_O_Q + 2]), roll=float(out[_O_Q + 1]),
        rocker=out[_O_ROCKER:_O_ROCKER + 2], bogie=out[_O_Q + 4:_O_Q + 6],
        wheel_centers=per_wheel[1], wheel_axes=per_wheel[2],
        in_contact=_IN_CONTACT[lifted], contact_points=per_wheel[0],
        clearance=out[_O_G:_O_G + 6], loads=out[_O_MU:_O_MU + 6], converged=sc[_O_CONV - _O_ITER] > 0.5,
        iterations=int(sc[0]), residual=sc[_O_RES - _O_ITER],
        limits_active=_LIMIT_NAMES[int(sc[_O_LIMITS_MASK - _O_ITER])], lifted=_LIFTED_NAMES[lifted],
        steer=st, off_map=sc[_O_OFFMAP - _O_ITER] > 0.5, rover=rv.name, coordinates=out[_O_Q:_O_Q + 6],
        center_of_mass=out[_O_COM:_O_COM + 3], basis=basis)
    return r


def settle_path(terrain, xs, ys, headings, *, rover=None, steer=None, initial=None, idd=None) -> SettlePath:
    """Settle a sequence of poses in one compiled loop, each warm-started from the one
    before (the first from `initial`, if given). `steer` is (4,) or (n, 4); `idd` the IDD
    joint angles for the centre of mass, as for :func:`settle`."""
    xs, ys, hs = np.broadcast_arrays(*(np.atleast_1d(np.asarray(v, dtype=float)) for v in (xs, ys, headings)))
    if xs.ndim != 1:
        raise ArgumentError("settle_path takes 1-D xs, ys, headings")
    if not (np.isfinite(xs).all() and np.isfinite(ys).all() and np.isfinite(hs).all()):
        raise ArgumentError("settle_path needs finite poses")
    n = xs.shape[0]
    hs = np.array(hs, dtype=float)  # the result's: a contiguous copy
    terrain = _terrain(terrain)
    rv = _rover(rover)
    geo = _pack_rover(rv, idd)
    rim, tread = _rim_tables(rv, terrain.resolution)
    st = _steer_array(steer, n)
    q0, basis, warm = _warm(initial)
    out = np.empty((n, _O_SIZE))
    out[:, _O_POS] = xs
    out[:, _O_POS + 1] = ys
    out[:, _O_HEADING] = hs
    bases = np.empty((n, 6), dtype=np.int64)
    elev, res, ox, oy = terrain.kernel_args
    _settle_path_kernel(elev, res, ox, oy, st, geo, rim, tread, q0, basis, warm, out.reshape(-1), bases.reshape(-1))
    return SettlePath(
        position=out[:, _O_POS:_O_POS + 3], heading=hs, pitch=out[:, _O_Q + 2], roll=out[:, _O_Q + 1],
        rocker=out[:, _O_ROCKER:_O_ROCKER + 2], bogie=out[:, _O_Q + 4:_O_Q + 6],
        wheel_centers=out[:, _O_C:_O_C + 18].reshape(n, 6, 3), wheel_axes=out[:, _O_A:_O_A + 18].reshape(n, 6, 3),
        in_contact=out[:, _O_CONTACT:_O_CONTACT + 6] > 0.5,
        contact_points=out[:, _O_P:_O_P + 18].reshape(n, 6, 3), clearance=out[:, _O_G:_O_G + 6],
        loads=out[:, _O_MU:_O_MU + 6], converged=out[:, _O_CONV] > 0.5,
        iterations=out[:, _O_ITER].astype(np.int64), residual=out[:, _O_RES],
        limits_active=out[:, _O_LIMITS:_O_LIMITS + 4] > 0.5, steer=st, off_map=out[:, _O_OFFMAP] > 0.5,
        rover=rv.name, coordinates=out[:, _O_Q:_O_Q + 6], center_of_mass=out[:, _O_COM:_O_COM + 3], basis=bases)
