"""Terrain: a regular height map in the MER site frame, its queries and its sources.

Grid. ``elevation[i, j]`` is the elevation (m, up positive) at the site-frame
point ``x = origin[0] + i*resolution`` (north), ``y = origin[1] + j*resolution``
(east). Between samples the surface is bilinear in each cell; outside the map it
is the edge value held constant (``h(x, y) = h(clamp(x), clamp(y))``), so the
gradient along a clamped axis is zero there. :meth:`Terrain.contains` says
whether a point is on the map; queries never raise for off-map points.

Normals. The site frame is z down and a surface point at elevation ``h`` has
``z = -h``, so the ground is the level set ``F(x, y, z) = z + h(x, y) = 0``.
``grad F = (h_x, h_y, 1)`` points into the ground (towards +z, down), hence the
upward (outward) unit normal in the site frame is::

    n = (-h_x, -h_y, -1) / sqrt(1 + h_x**2 + h_y**2)

Its z component is always negative; on a slope its horizontal part points
downhill.

Sources (:meth:`Terrain.load`): a Terrain, an ``.npz`` file (``elevation``,
``resolution``, optional ``origin``), a mesh (``.obj .ply .stl .glb``), a DEM
(GeoTIFF ``.tif``, PDS ``.img/.lbl/.xml``, with ``:crop=...,cell=...`` options; see
:mod:`rehearsal.model.terrain.dem`) or a generator spec ``name:key=value,...`` (see
:func:`parse_spec`).
"""
from __future__ import annotations

import math
import os
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rehearsal.errors import TerrainError
from rehearsal.model.terrain.dem import DEM_SUFFIXES, DemOptions, is_dem_source, read_dem, split_source
from rehearsal.model.terrain.generators import GENERATORS, generate
from rehearsal.model.terrain.kernels import bilinear_many
from rehearsal.model.terrain.limits import (
    MAX_ABS_ELEVATION, MAX_CELLS, MAX_COMPRESSION_RATIO, MAX_ROCKS, MIN_SAMPLES,
)
from rehearsal.model.terrain.mesh import (
    DEFAULT_MESH_RESOLUTION, MESH_FRAMES, MESH_SUFFIXES, rasterise_mesh, read_mesh_triangles,
)
from rehearsal.model.terrain.rocks import cumulative_fractional_area


def _fail(name: str, what: str) -> TerrainError:
    return TerrainError(f"terrain {name}: {what}")


def _check_resolution(resolution, name: str) -> float:
    if isinstance(resolution, (bool, np.bool_)):
        raise _fail(name, f"resolution must be a number, got {resolution!r}")
    try:
        arr = np.asarray(resolution, dtype=float)
    except (TypeError, ValueError):
        raise _fail(name, f"resolution must be a number, got {resolution!r}") from None
    if arr.size != 1:
        raise _fail(name, f"resolution must be a scalar, got shape {arr.shape}")
    res = float(arr.reshape(()))
    if not math.isfinite(res) or res <= 0.0:
        raise _fail(name, f"resolution must be finite and > 0, got {res!r}")
    return res


def _check_origin(origin, name: str) -> tuple[float, float]:
    try:
        arr = np.asarray(origin, dtype=float)
    except (TypeError, ValueError):
        raise _fail(name, f"origin must be two numbers (x north, y east), got {origin!r}") from None
    if arr.shape != (2,) or not np.all(np.isfinite(arr)):
        raise _fail(name, f"origin must be two finite numbers (x north, y east), got {origin!r}")
    return float(arr[0]), float(arr[1])


#: dtype kinds a height map may have: float, signed and unsigned integer (not bool,
#: complex, object, string or structured).
REAL_KINDS = "fiu"


def _real_dtype(dtype: np.dtype, what: str, name: str) -> None:
    if dtype.kind not in REAL_KINDS:
        raise _fail(name, f"{what} must be a numeric array of real numbers, got dtype {dtype}"
                          + (" (complex values have no elevation)" if dtype.kind == "c" else ""))


def _check_elevation(elevation, name: str) -> np.ndarray:
    try:
        raw = np.asarray(elevation)
    except (TypeError, ValueError):
        raise _fail(name, "elevation is not a numeric array") from None
    if raw.dtype.kind == "O":
        try:
            raw = raw.astype(np.float64)  # nested Python numbers come as objects only when ragged
        except (TypeError, ValueError):
            raise _fail(name, "elevation is not a numeric array") from None
    _real_dtype(raw.dtype, "elevation", name)
    if raw.size > MAX_CELLS:
        raise _fail(name, f"elevation has {raw.size} samples ({'x'.join(map(str, raw.shape))}), more than "
                          f"{MAX_CELLS} (rehearsal.model.terrain.limits.MAX_CELLS)")
    arr = np.array(raw, dtype=np.float64, order="C", copy=True)
    if arr.ndim != 2:
        raise _fail(name, f"elevation must be a 2-D array, got {arr.ndim}-D with shape {arr.shape}")
    if arr.shape[0] < MIN_SAMPLES or arr.shape[1] < MIN_SAMPLES:
        raise _fail(name, f"elevation is {arr.shape[0]}x{arr.shape[1]}; at least "
                          f"{MIN_SAMPLES}x{MIN_SAMPLES} samples are needed")
    bad = ~np.isfinite(arr)
    if bad.any():
        first = tuple(int(v) for v in np.argwhere(bad)[0])
        raise _fail(name, f"elevation has {int(bad.sum())} NaN/inf value(s), first at index {first}")
    big = np.abs(arr) > MAX_ABS_ELEVATION
    if big.any():
        first = tuple(int(v) for v in np.argwhere(big)[0])
        raise _fail(name, f"elevation {arr[first]:g} m at index {first} is outside +-{MAX_ABS_ELEVATION:g} m "
                          "(rehearsal.model.terrain.limits.MAX_ABS_ELEVATION: a unit or format error)")
    arr.setflags(write=False)
    return arr


def _check_rocks(rocks, name: str) -> np.ndarray | None:
    if rocks is None:
        return None
    try:
        raw = np.asarray(rocks)
        _real_dtype(raw.dtype, "rocks", name)
        if raw.size > 3 * MAX_ROCKS:
            raise _fail(name, f"rocks has {raw.size // 3} rows, more than {MAX_ROCKS} "
                              "(rehearsal.model.terrain.limits.MAX_ROCKS)")
        arr = np.array(raw, dtype=np.float64, order="C", copy=True).reshape(-1, 3)
    except (TypeError, ValueError) as e:
        if isinstance(e, TerrainError):
            raise
        raise _fail(name, "rocks must be an (N, 3) array of (x, y, D)") from None
    if not np.all(np.isfinite(arr)) or np.any(arr[:, 2] <= 0.0):
        raise _fail(name, "rocks must be finite (x, y, D) rows with D > 0")
    arr.setflags(write=False)
    return arr


#: The arrays an .npz terrain may hold: name -> (largest element count, what it is).
NPZ_FIELDS = {
    "elevation": (MAX_CELLS, "the height map"),
    "resolution": (1, "a scalar"),
    "origin": (2, "two numbers"),
    "rocks": (3 * MAX_ROCKS, "an (N, 3) rock list"),
}


def npz_header(zf: zipfile.ZipFile, member: str) -> tuple[tuple[int, ...], np.dtype, int]:
    """(shape, dtype, header bytes) of the .npy ``member`` of an open zip, read from its
    header alone (numpy.lib.format), nothing of its data."""
    fmt = np.lib.format
    with zf.open(member) as f:
        version = fmt.read_magic(f)
        if version == (1, 0):
            shape, _, dtype = fmt.read_array_header_1_0(f)
        elif version == (2, 0):
            shape, _, dtype = fmt.read_array_header_2_0(f)
        else:
            raise ValueError(f"unsupported .npy format version {version}")
        return tuple(int(n) for n in shape), np.dtype(dtype), f.tell()


def _check_npz(path: Path) -> None:
    """Refuse an .npz whose arrays the loader would not keep, from their headers and the zip
    directory, before any array is read: an unknown dtype, more elements than NPZ_FIELDS
    allows, a member whose stored size disagrees with its header, or a compression ratio
    past MAX_COMPRESSION_RATIO (a zip bomb)."""
    try:
        with zipfile.ZipFile(path) as zf:
            members = {i.filename: i for i in zf.infolist()}
            for field, (limit, what) in NPZ_FIELDS.items():
                info = members.get(field + ".npy")
                if info is None:
                    continue
                if info.compress_size > 0 and info.file_size > 1 << 20 and \
                        info.file_size / info.compress_size > MAX_COMPRESSION_RATIO:
                    raise _fail(str(path), f"'{field}' expands {info.file_size / info.compress_size:.0f}-fold "
                                           f"({info.compress_size} to {info.file_size} bytes), more than "
                                           f"{MAX_COMPRESSION_RATIO} (limits.MAX_COMPRESSION_RATIO): not a "
                                           "compressed array")
                shape, dtype, header = npz_header(zf, info.filename)
                _real_dtype(dtype, f"'{field}'", str(path))
                count = math.prod(shape)
                if count > limit:
                    raise _fail(str(path), f"'{field}' is {'x'.join(map(str, shape))} ({count} elements); "
                                           f"it must be {what} of at most {limit} elements "
                                           f"(rehearsal.model.terrain.limits)")
                if info.file_size > header + count * dtype.itemsize + 64:
                    raise _fail(str(path), f"'{field}' stores {info.file_size} bytes but its header says "
                                           f"{header + count * dtype.itemsize}: a malformed array")
    except TerrainError:
        raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError, RuntimeError,
            NotImplementedError, SyntaxError, zlib.error) as e:
        raise TerrainError(f"cannot read terrain file {path}: {type(e).__name__}: {e}") from e


def _looks_like_spec(text: str) -> bool:
    """Not an existing file, no file extension we read (nor a DEM with options), and
    ``name:...`` or a bare generator name."""
    if os.path.exists(text) or Path(text).suffix.lower() in (".npz", *MESH_SUFFIXES) or is_dem_source(text):
        return False
    return ":" in text or text.strip() in GENERATORS


@dataclass(frozen=True, eq=False)
class Terrain:
    """A height map in the MER site frame (see the module docstring for the conventions).

    Build it with :meth:`from_array`, :meth:`load`, :meth:`from_npz`, :meth:`from_mesh`,
    :meth:`from_dem` or :meth:`from_spec`. Arrays are copied and read-only. ``rocks`` is the (N, 3) list of
    placed rocks ``(x, y, D)`` for a ``rocks`` spec, else None.
    """

    elevation: np.ndarray
    resolution: float
    origin: tuple[float, float] = (0.0, 0.0)
    name: str = "<array>"
    rocks: np.ndarray | None = None

    def __post_init__(self):
        name = str(self.name)
        object.__setattr__(self, "name", name)
        object.__setattr__(self, "elevation", _check_elevation(self.elevation, name))
        object.__setattr__(self, "resolution", _check_resolution(self.resolution, name))
        object.__setattr__(self, "origin", _check_origin(self.origin, name))
        object.__setattr__(self, "rocks", _check_rocks(self.rocks, name))

    def __reduce__(self):  # re-validate on unpickling so arrays come back read-only
        return (Terrain, (self.elevation, self.resolution, self.origin, self.name, self.rocks))

    def __repr__(self) -> str:
        nr = "" if self.rocks is None else f", {len(self.rocks)} rocks"
        return (f"Terrain({self.name!r}, {self.shape[0]}x{self.shape[1]} at {self.resolution} m, "
                f"origin={self.origin}{nr})")

    # -- construction --

    @classmethod
    def from_array(cls, elevation, resolution, origin=(0.0, 0.0), *, name: str = "<array>",
                   rocks=None) -> "Terrain":
        """``elevation[i, j]`` (m, up) at x = origin[0] + i*resolution (north),
        y = origin[1] + j*resolution (east)."""
        return cls(elevation, resolution, origin, name, rocks)

    @classmethod
    def load(cls, source, *, resolution: float | None = None) -> "Terrain":
        """A Terrain from a Terrain (returned as is), a file path (``.npz``, mesh or DEM),
        a DEM with options (``dtm.tif:crop=x0,y0,x1,y1,cell=R,nodata=nearest``, see
        :mod:`~rehearsal.model.terrain.dem`) or a generator spec string. ``resolution`` is
        for meshes only (default 0.05 m).

        A string is a file if it exists, else a DEM source if it has a DEM extension
        before its first ``:``, else a spec if it contains ``:`` or is a bare generator
        name, else a (missing) file.
        """
        if isinstance(source, Terrain):
            if resolution is not None:
                raise TerrainError(f"resolution= only applies to mesh files, not to {source.name}")
            return source
        if isinstance(source, str) and _looks_like_spec(source):
            if resolution is not None:
                raise TerrainError(f"resolution= only applies to mesh files; set it in the spec "
                                   f"'{source}' as resolution=...")
            return cls.from_spec(source)
        if not isinstance(source, (str, os.PathLike)):
            raise TerrainError(f"cannot make a terrain from {type(source).__name__} {source!r}")
        if isinstance(source, str) and not os.path.exists(source) and is_dem_source(source):
            if resolution is not None:
                raise TerrainError(f"resolution= only applies to mesh files; resample a DEM with "
                                   f"'{source}:cell=...'")
            path, options = split_source(source)
            return cls(*read_dem(path, options, name=source.strip()))
        path = Path(source)
        suffix = path.suffix.lower()
        if suffix == ".npz":
            if resolution is not None:
                raise TerrainError(f"resolution= only applies to mesh files, not to {path}")
            return cls.from_npz(path)
        if suffix in MESH_SUFFIXES:
            return cls.from_mesh(path, resolution=DEFAULT_MESH_RESOLUTION if resolution is None else resolution)
        if suffix in DEM_SUFFIXES:
            if resolution is not None:
                raise TerrainError(f"resolution= only applies to mesh files; resample a DEM with "
                                   f"'{path}:cell=...'")
            return cls.from_dem(path)
        if not path.exists():
            raise TerrainError(f"terrain file not found and not a generator spec: {source}")
        raise TerrainError(f"unsupported terrain file extension '{path.suffix}' in {path}; "
                           f"use .npz, a DEM ({', '.join(DEM_SUFFIXES)}) or a mesh ({', '.join(MESH_SUFFIXES)})")

    @classmethod
    def from_npz(cls, path) -> "Terrain":
        """Read ``elevation``, ``resolution`` and optional ``origin`` (and ``rocks``) from npz."""
        path = Path(path)
        if not path.is_file():
            raise TerrainError(f"terrain file not found: {path}")
        if not zipfile.is_zipfile(path):
            raise TerrainError(f"terrain file {path} is not an .npz archive (numpy.savez writes one)")
        _check_npz(path)  # sizes and dtypes from the headers, before anything is allocated
        try:
            with np.load(path, allow_pickle=False) as z:
                keys = set(z.files)
                if "elevation" not in keys:
                    raise TerrainError(f"terrain file {path} has no 'elevation' array "
                                       f"(found: {', '.join(sorted(keys)) or 'nothing'})")
                if "resolution" not in keys:
                    raise TerrainError(f"terrain file {path} has no 'resolution'")
                elevation = z["elevation"]
                res = z["resolution"]
                origin = z["origin"] if "origin" in keys else (0.0, 0.0)
                rocks = z["rocks"] if "rocks" in keys else None
        except TerrainError:
            raise
        except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError, RuntimeError,
                NotImplementedError, zlib.error) as e:
            raise TerrainError(f"cannot read terrain file {path}: {type(e).__name__}: {e}") from e
        return cls(elevation, res, origin, str(path), rocks)

    @classmethod
    def from_mesh(cls, path, resolution: float = DEFAULT_MESH_RESOLUTION, *, bounds=None,
                  frame: str = "neu") -> "Terrain":
        """Rasterise a mesh file by vertical rays on a grid of spacing ``resolution``.

        The grid starts at the mesh's (xmin, ymin) and covers its xy bounding box, or
        ``bounds = ((xmin, xmax), (ymin, ymax))``. ``frame`` names the mesh axes (see
        ``MESH_FRAMES``; default x north, y east, z up). More than ``MAX_MISSING_FRACTION``
        of grid points without a hit is an error; fewer are filled from the nearest hit.
        """
        path = Path(path)
        res = _check_resolution(resolution, str(path))
        if frame not in MESH_FRAMES:
            raise TerrainError(f"unknown mesh frame {frame!r}; known: {', '.join(MESH_FRAMES)}")
        if not path.is_file():
            raise TerrainError(f"terrain mesh not found: {path}")
        if path.suffix.lower() not in MESH_SUFFIXES:
            raise TerrainError(f"unsupported mesh extension '{path.suffix}' in {path}")
        triangles = read_mesh_triangles(path) * np.asarray(MESH_FRAMES[frame])
        elevation, origin = rasterise_mesh(triangles, res, bounds=bounds, name=str(path))
        return cls(elevation, res, origin, str(path))

    @classmethod
    def from_dem(cls, path, *, crop=None, cell: float | None = None, nodata: str = "refuse",
                 site=(0.0, 0.0)) -> "Terrain":
        """Read a GeoTIFF or PDS3/PDS4 DEM (optional extra ``mer-rehearsal[dem]``).

        ``crop = (x0, y0, x1, y1)`` site metres; ``cell`` resamples to that spacing (m);
        ``nodata`` is ``"refuse"`` or ``"nearest"``; ``site = (northing, easting)`` of the
        site origin in map metres. Conventions in :mod:`rehearsal.model.terrain.dem`.
        """
        options = DemOptions(crop=None if crop is None else tuple(float(v) for v in crop),
                             cell=None if cell is None else float(cell), nodata=nodata,
                             site=tuple(float(v) for v in site))
        return cls(*read_dem(path, options))

    @classmethod
    def from_spec(cls, spec: str) -> "Terrain":
        """A generated terrain from ``name:key=value,...`` (see :func:`parse_spec`)."""
        return cls(*generate(spec))

    def save(self, path) -> Path:
        """Write ``elevation``, ``resolution``, ``origin`` (and ``rocks``) to an ``.npz`` file."""
        path = Path(path)
        if path.suffix.lower() != ".npz":
            raise TerrainError(f"terrain files are saved as .npz, got {path}")
        arrays = dict(elevation=self.elevation, resolution=np.float64(self.resolution),
                      origin=np.asarray(self.origin))
        if self.rocks is not None:
            arrays["rocks"] = self.rocks
        try:
            with open(path, "wb") as f:
                np.savez(f, **arrays)
        except OSError as e:
            raise TerrainError(f"cannot write terrain file {path}: {e}") from e
        return path

    # -- geometry --

    @property
    def source(self) -> str:
        """Where the terrain came from (file path, spec or ``<array>``), for reports."""
        return self.name

    @property
    def shape(self) -> tuple[int, int]:
        return self.elevation.shape

    @property
    def bounds(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """((xmin, xmax), (ymin, ymax)) of the sample sites, m."""
        (nx, ny), r, (ox, oy) = self.shape, self.resolution, self.origin
        return (ox, ox + (nx - 1) * r), (oy, oy + (ny - 1) * r)

    @property
    def x(self) -> np.ndarray:
        """North coordinates of the rows (m)."""
        return self.origin[0] + self.resolution * np.arange(self.shape[0])

    @property
    def y(self) -> np.ndarray:
        """East coordinates of the columns (m)."""
        return self.origin[1] + self.resolution * np.arange(self.shape[1])

    @property
    def kernel_args(self) -> tuple[np.ndarray, float, float, float]:
        """``(elev, res, ox, oy)``, the leading arguments of :func:`bilinear`."""
        return self.elevation, self.resolution, self.origin[0], self.origin[1]

    # -- queries (vectorised; off-map points clamp to the edge, see module docstring) --

    def _query(self, x, y):
        xb, yb = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        h, gx, gy = bilinear_many(*self.kernel_args, np.ascontiguousarray(xb).ravel(),
                                  np.ascontiguousarray(yb).ravel())
        return h.reshape(xb.shape), gx.reshape(xb.shape), gy.reshape(xb.shape)

    def elevation_at(self, x, y):
        """Bilinear elevation h(x, y) (m, up); arrays broadcast, scalars give a float."""
        h, _, _ = self._query(x, y)
        return float(h) if h.ndim == 0 else h

    def gradient_at(self, x, y):
        """``(dh/dx, dh/dy)`` of the bilinear surface (rise per metre north, east)."""
        _, gx, gy = self._query(x, y)
        return (float(gx), float(gy)) if gx.ndim == 0 else (gx, gy)

    def normal_at(self, x, y) -> np.ndarray:
        """Upward unit normals in the site frame (z down), shape (..., 3); n_z < 0."""
        _, gx, gy = self._query(x, y)
        inv = 1.0 / np.sqrt(1.0 + gx * gx + gy * gy)
        return np.stack([-gx * inv, -gy * inv, -inv], axis=-1)

    def contains(self, x, y):
        """True where (x, y) lies on the map (edges included)."""
        (x0, x1), (y0, y1) = self.bounds
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        inside = (x >= x0) & (x <= x1) & (y >= y0) & (y <= y1)
        return bool(inside) if inside.ndim == 0 else inside

    def contains_all(self, points) -> bool:
        """Whether every point (rows x, y[, z]: a few wheel centres) lies on the map, edges
        included: :meth:`contains` for a handful of points, on Python numbers (deep-sim asks
        at every update, where numpy's per-call cost is most of the test)."""
        (x0, x1), (y0, y1) = self.bounds
        rows = points.tolist() if isinstance(points, np.ndarray) else points
        return all(x0 <= p[0] <= x1 and y0 <= p[1] <= y1 for p in rows)

    def rock_stats(self, diameters) -> np.ndarray:
        """Measured cumulative fractional area of placed rocks with diameter >= each D,
        over the map area (compare with :func:`golombek_cfa`)."""
        if self.rocks is None:
            raise TerrainError(f"terrain {self.name} has no rock list (not a rocks spec)")
        (x0, x1), (y0, y1) = self.bounds
        return cumulative_fractional_area(self.rocks, (x1 - x0) * (y1 - y0), diameters)
