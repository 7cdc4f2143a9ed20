"""PosedScene -> a Mitsuba scene description (a plain dict; meshes as numpy arrays).

`translate` is pure numpy (no Mitsuba import), so its output can be inspected and tested;
`load` turns the description into a Mitsuba scene. Scenes of many objects stay fast because we
build the geometry ourselves (mitsuba-notes 2c, 2d): one merged mesh per material and one
`ellipsoids` shape per material for all spheres, instead of one Mitsuba shape per object.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

import materials
from bsdl import nodes as n
from bsdl.errors import Loc
from bsdl.pose import PosedCamera, PosedScene
from renderfarm.errors import RenderError
from renderfarm.io.views import view_for

from .geometry import MeshData, merge, tessellate


@dataclass(frozen=True, slots=True)
class RenderSettings:
    """What, besides the posed scene, determines a frame's pixels."""

    spp: int = 16
    max_depth: int = 6
    resolution: tuple[int, int] | None = None  # overrides the scene's camera resolution
    seed: int = 0
    quality: float = 1.0  # tessellation fineness
    compat: str | None = None
    # Python BSDFs (classic Phong, unlit emission) cost nothing in llvm but 20-40x in scalar, where
    # built-in approximations are used instead (materials' python_plugins).
    python_plugins: bool = True
    resolution_scale: float = 1.0  # of the camera's resolution, when no resolution is given
    denoise: bool = False  # Open Image Denoise with albedo and normal AOVs (renderfarm.frame.denoise)
    denoise_quality: str = "high"  # OIDN's "high", "balanced" or "fast" model
    time_limit: float | None = None  # seconds per frame: render passes of `spp` until it is spent
    # "path" (Mitsuba's path tracer, physically based) or "whitted" (the original raytracer's
    # shading, renderfarm.frame.whitted); --compat booga implies "whitted" unless told otherwise.
    integrator: str = "path"
    # How the frames are meant to be seen (renderfarm.io.views.VIEWS), recorded in each EXR's
    # header for the movie and stills; not in fingerprint(): it changes no pixel. None: the
    # integrator's own (view_for).
    view: str | None = None

    def __post_init__(self) -> None:
        # What the integrator implies, decided here once for every caller: the whitted
        # integrator has no noise to denoise, and each integrator has its own default view.
        if self.integrator == "whitted" and self.denoise:
            object.__setattr__(self, "denoise", False)
        if self.view is None:
            object.__setattr__(self, "view", view_for(self.integrator))

    def fingerprint(self) -> dict[str, Any]:
        # The integrator only when it is not the path tracer: folders rendered before it existed
        # stay current.
        extra = {} if self.integrator == "path" else {"integrator": self.integrator}
        return {**extra, "spp": self.spp, "max_depth": self.max_depth, "resolution": self.resolution, "seed": self.seed,
                "quality": self.quality, "compat": self.compat, "python_plugins": self.python_plugins,
                "resolution_scale": self.resolution_scale, "denoise": self.denoise,
                "denoise_quality": self.denoise_quality if self.denoise else None, "time_limit": self.time_limit}


def resolution_of(posed: PosedScene, settings: RenderSettings) -> tuple[int, int]:
    """The rendered size: the explicit resolution, else the camera's times the preset's scale."""
    if settings.resolution is not None:
        return settings.resolution
    width, height = posed.camera.resolution  # translate() has checked there is a camera
    if settings.resolution_scale == 1.0:
        return width, height
    return max(1, round(width * settings.resolution_scale)), max(1, round(height * settings.resolution_scale))


def _sensor(cam: PosedCamera, width: int, height: int, settings: RenderSettings) -> dict[str, Any]:
    """BOOGA's view (reference 8): horizontal fov h; the vertical one derived for square pixels
    unless two values are given; orthographic width 2 tan(h/2) world units at any distance."""
    h, v = cam.fov_deg
    derived_v = 2.0 * math.degrees(math.atan(height * math.tan(math.radians(h) / 2.0) / width))
    if not cam.fov_explicit or settings.resolution is not None:
        v = derived_v  # square pixels at the resolution actually rendered
    frame = cam.to_world  # columns: u (right), v (up), n (forward), eye
    right, up, forward, eye = frame[:3, 0], frame[:3, 1], frame[:3, 2], frame[:3, 3]
    # Mitsuba's camera space: +z forward, +y up, +x to the left (look_at's convention).
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = -right, up, forward, eye
    film = {"type": "hdrfilm", "width": width, "height": height, "rfilter": {"type": "box"},
            "pixel_format": "rgba", "component_format": "float32"}
    sampler = {"type": "independent", "sample_count": settings.spp, "seed": settings.seed}
    # --compat booga: the original's rays leave pixel x at (x - W/2 - 0.5) pixel steps from the
    # view axis (perspective) or (x - W/2) (orthographic) instead of the symmetric (x + 0.5 - W/2),
    # with y counted upwards: its image sits one (half a) pixel right and up of the symmetric one.
    compat = settings.compat == "booga"
    if cam.type == "orthographic":
        half_w = math.tan(math.radians(h) / 2.0)
        half_h = math.tan(math.radians(v) / 2.0)
        if compat:  # the view shifted by half a pixel step left and down
            m[:3, 3] = eye - right * (half_w / width) - up * (half_h / height)
        # Mitsuba's orthographic view spans x in [-1, 1] and y in [-H/W, H/W] before scaling.
        m = m @ np.diag([half_w, half_h * width / height, 1.0, 1.0])
        return {"type": "orthographic", "to_world": m, "film": film, "sampler": sampler}
    sensor = {"type": "perspective", "fov": h, "fov_axis": "x", "to_world": m, "film": film, "sampler": sampler,
              "near_clip": 1e-3, "far_clip": 1e7}
    if compat:
        # Fractions of the film: +x moves the picture left, +y up (measured on Mitsuba 3.9).
        sensor.update(principal_point_offset_x=-1.0 / width, principal_point_offset_y=1.0 / height)
    if abs(v - derived_v) > 1e-6:
        # Two angles that distort: Mitsuba's perspective camera has square pixels only (it refuses
        # a scaled camera transform), so the film gets the height at which square pixels span v,
        # and the image is resampled to the requested height afterwards (`__resample__`).
        film["height"] = max(1, round(width * math.tan(math.radians(v) / 2) / math.tan(math.radians(h) / 2)))
        sensor["__resample__"] = (width, height)
    return sensor


def point_light_intensity(luminance: float, color: tuple, position: np.ndarray,
                          bounds: tuple[np.ndarray, np.ndarray] | None) -> list[float]:
    """The original had no distance falloff; Mitsuba's point lights fall off with 1/r^2. A
    diffuse surface at distance r from intensity pi*r^2*L*c returns what the unattenuated light
    L*c gave (mitsuba-notes 4), so r is the distance from the light to the centre of the scene's
    bounds: the exposure the author saw there, with physical falloff around it."""
    r = 1.0
    if bounds is not None:
        r = max(float(np.linalg.norm(position - 0.5 * (bounds[0] + bounds[1]))), 1e-3)
    scale = math.pi * r * r * luminance
    return [scale * c for c in color]


def _quaternions(r: np.ndarray) -> np.ndarray:
    """Unit quaternions (x, y, z, w) of a stack of rotation matrices (N, 3, 3)."""
    q = np.empty((len(r), 4))
    t = np.trace(r, axis1=1, axis2=2)
    for i in range(len(r)):  # branchy, but only for the spheres' own rotations
        m = r[i]
        if t[i] > 0:
            s = np.sqrt(t[i] + 1.0) * 2
            q[i] = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s]
        else:
            a = int(np.argmax(np.diag(m)))
            b, c = (a + 1) % 3, (a + 2) % 3
            s = np.sqrt(1.0 + m[a, a] - m[b, b] - m[c, c]) * 2
            q[i, a] = 0.25 * s
            q[i, b] = (m[b, a] + m[a, b]) / s
            q[i, c] = (m[c, a] + m[a, c]) / s
            q[i, 3] = (m[c, b] - m[b, c]) / s
    return q


def _ellipsoids(centers: np.ndarray, radii: np.ndarray, worlds: np.ndarray):  # noqa: ANN202
    """Spheres under any affine map are ellipsoids: centres, semi-axes and rotations from one
    batched SVD of the linear parts (grown, sheared and non-uniformly scaled spheres stay
    analytic). Degenerate ones (a zero axis) are dropped."""
    linear = worlds[:, :3, :3] * radii[:, None, None]
    u, sigma, _ = np.linalg.svd(linear)
    u[np.linalg.det(u) < 0, :, 2] *= -1  # a proper rotation; the SVD's signs are free
    keep = sigma.min(axis=1) > 1e-12
    world_centers = np.einsum("nij,nj->ni", worlds[:, :3, :3], centers) + worlds[:, :3, 3]
    return world_centers[keep], sigma[keep], _quaternions(u[keep])


# Primitives folded into a unit shape and a local matrix, so that thousands of boxes or tubes of
# different sizes share one tessellation and merge in one batched product.
_UNIT_BOX = n.Box("box", Loc("<unit box>", 0, 0), corner1=(0.0, 0.0, 0.0), corner2=(1.0, 1.0, 1.0))


def canonical_mesh(node: n.Object, quality: float, units: dict):  # noqa: ANN202 - (MeshData | None, local 4x4)
    if isinstance(node, n.Box):
        (a0, a1, a2), (b0, b1, b2) = node.corner1, node.corner2
        lo = (min(a0, b0), min(a1, b1), min(a2, b2))
        m = np.array([[max(a0, b0) - lo[0], 0, 0, lo[0]], [0, max(a1, b1) - lo[1], 0, lo[1]],
                      [0, 0, max(a2, b2) - lo[2], lo[2]], [0, 0, 0, 1.0]])
        key = ("box", quality)
        if key not in units:
            units[key] = tessellate(_UNIT_BOX, quality)
        return units[key], m
    if isinstance(node, n.Cylinder):
        (sx, sy, sz), (ex, ey, ez) = node.start, node.end
        ax, ay, az = ex - sx, ey - sy, ez - sz
        length = math.sqrt(ax * ax + ay * ay + az * az)
        if length > 1e-12:
            zx, zy, zz = ax / length, ay / length, az / length
            hx, hy, hz = (1.0, 0.0, 0.0) if abs(zx) < 0.9 else (0.0, 1.0, 0.0)
            xx, xy, xz = hy * zz - hz * zy, hz * zx - hx * zz, hx * zy - hy * zx  # helper x z
            norm = math.sqrt(xx * xx + xy * xy + xz * xz)
            xx, xy, xz = xx / norm, xy / norm, xz / norm
            yx, yy, yz = zy * xz - zz * xy, zz * xx - zx * xz, zx * xy - zy * xx  # z x x
            r = node.radius
            m = np.array([[xx * r, yx * r, ax, sx], [xy * r, yy * r, ay, sy], [xz * r, yz * r, az, sz],
                          [0, 0, 0, 1.0]])
            key = ("cylinder", node.closed, node.precision, quality)
            if key not in units:
                units[key] = tessellate(n.Cylinder("cylinder", node.loc, radius=1.0, start=(0.0, 0.0, 0.0),
                                                   end=(0.0, 0.0, 1.0), closed=node.closed,
                                                   precision=node.precision), quality)
            return units[key], m
    return tessellate(node, quality), None


def _column_min(points: np.ndarray) -> np.ndarray:
    # Per column: numpy's axis-0 reduction over (N, 3) rows is about 9x slower than three
    # strided 1-D reductions, and this runs over every merged vertex of every frame.
    return np.array([points[:, i].min() for i in range(points.shape[1])])


def _column_max(points: np.ndarray) -> np.ndarray:
    return np.array([points[:, i].max() for i in range(points.shape[1])])


class TranslationMemo:
    """The previous frame's merged geometry, reused for the material groups whose inputs (the same
    tessellations under the same matrices) did not change: static scenery is merged once, not
    every frame. translate() is a pure function of those inputs, so a hit gives exactly what a
    fresh merge would. It keeps one frame's results, so memory stays bounded."""

    def __init__(self) -> None:
        self._previous: dict[Any, Any] = {}
        self._current: dict[Any, Any] = {}
        # The last frame's shapes and lights as a whole, with exactly what they depend on: a frame
        # posed from the same records with bit-identical matrices, camera and lights (static
        # scenery, a city) skips the per-shape loop too (Bern's 25,563 shapes: 0.2 s a frame).
        # Exact, not the rounded posed-scene hash: a re-rendered frame must equal the full run's.
        # What other integrators keep from frame to frame (renderfarm.frame.whitted.GeometryMemo).
        self.integrator_state: dict[str, Any] = {}
        self._scenery_records: tuple | None = None  # held, so that `is` cannot meet a reused id
        self._scenery_key: tuple | None = None
        self._scenery: dict[str, Any] | None = None

    def same_scenery(self, posed: PosedScene, key: tuple) -> dict[str, Any] | None:
        """The last frame's scenery if `posed` has the same records (the same object, not an
        equal one: comparing records would compare every node) and `key`."""
        if self._scenery_records is posed.shape_records and self._scenery_key == key:
            return self._scenery
        return None

    def keep_scenery(self, posed: PosedScene, key: tuple, scenery: dict[str, Any]) -> None:
        """Remember this frame's scenery for same_scenery."""
        self._scenery_records, self._scenery_key, self._scenery = posed.shape_records, key, scenery

    def get(self, key: Any, build: Any) -> Any:  # build: a zero-argument callable
        value = self._previous.get(key)
        if value is None:
            value = build()
        self._current[key] = value
        return value

    def advance(self) -> None:
        """Start a frame: what the last one used becomes what this one may reuse."""
        self._previous, self._current = self._current, {}


def _merged(group_key: Any, meshes: list, memo: TranslationMemo | None) -> tuple[MeshData, np.ndarray, np.ndarray]:
    """(merged mesh, lower, upper bounds) of a group's (mesh, matrix) list."""

    def build() -> tuple[MeshData, np.ndarray, np.ndarray]:
        mesh = merge(meshes)
        if not len(mesh.positions):
            return mesh, np.full(3, np.inf), np.full(3, -np.inf)
        return mesh, _column_min(mesh.positions), _column_max(mesh.positions)

    if memo is None:
        return build()
    # The key holds the tessellations themselves (identity; kept alive, so ids cannot be reused)
    # and the matrices' bytes.
    key = ("mesh", group_key, tuple(m for m, _ in meshes), b"".join(np.asarray(w).tobytes() for _, w in meshes))
    return memo.get(key, build)


# What a material group's meshes become in translate(stand_ins=True).
_STAND_IN = MeshData(np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]), np.array([[0, 1, 2]]))

NO_CAMERA = "the scene has no camera that is on (the original: 'camera declaration missing')"


def translate(posed: PosedScene, settings: RenderSettings, memo: TranslationMemo | None = None, *,
              stand_ins: bool = False) -> dict[str, Any]:
    """The scene description for one posed frame (see the module docstring). With a `memo`
    kept across the frames of one scene, unchanged material groups are not merged again. With
    `stand_ins` every material group's meshes are one stand-in triangle (nothing is tessellated):
    the same shapes, BSDFs, emitters and lights for a load check at a fraction of the cost."""
    if posed.camera is None:
        raise RenderError(NO_CAMERA)
    width, height = resolution_of(posed, settings)
    desc: dict[str, Any] = {
        "type": "scene",
        # No hide_emitters and no environment: BOOGA's background is only what missing camera
        # rays show, composited over the alpha afterwards (materials' contract).
        "integrator": {"type": "path", "max_depth": settings.max_depth},
        "sensor": _sensor(posed.camera, width, height, settings),
    }
    if memo is None or stand_ins:
        desc.update(_scenery(posed, settings, None, stand_ins))
        return desc
    # The eye decides which spheres are tessellated (_far_sphere). It moves only with its item's
    # matrix, which the key has already; named, so that the key says what the scenery depends on.
    key = (posed.item_worlds.tobytes(), repr(_lights_and_background(posed)), settings.quality,
           settings.python_plugins, settings.integrator, posed.camera.eye.tobytes())
    scenery = memo.same_scenery(posed, key)
    if scenery is None:
        memo.advance()
        scenery = _scenery(posed, settings, memo)
        memo.keep_scenery(posed, key, scenery)
    desc.update(scenery)
    return desc


def _lights_and_background(posed: PosedScene) -> tuple:
    """What of the camera and lights the scenery depends on (BSDF backgrounds, light intensities)."""
    return (tuple(posed.camera.background), tuple((lt.type, lt.luminance, tuple(lt.color),
                                                   None if lt.position is None else tuple(lt.position.tolist()))
                                                  for lt in posed.lights))


def srgb_colours(settings: RenderSettings) -> bool:
    """Whether the scene's colours are read as sRGB-encoded values and decoded to linear ones: the
    path tracer's treatment (README "Colours in the path tracer"). The original wrote its linear
    colours straight into 8-bit files, so the author picked them as display values; the movie
    encodes the linear render with the sRGB curve, which gives those values back."""
    return settings.integrator == "path"


def scene_colour(color: Any, settings: RenderSettings) -> list[float]:
    """A BSDL colour (light, background) as the renderer's linear value (see srgb_colours)."""
    return materials.linear_colour(color, srgb_colours(settings))


def background_radiance(posed: PosedScene, settings: RenderSettings) -> list[float]:
    """What camera rays that miss show (composited over the film's alpha, and the colour of
    untextured objects): the camera background as a linear value."""
    return scene_colour(posed.camera.background, settings)


def _scenery(posed: PosedScene, settings: RenderSettings, memo: TranslationMemo | None,
             stand_ins: bool = False) -> dict[str, Any]:
    """The frame's shapes (merged meshes, ellipsoid sets) with their BSDFs, and its lights."""
    desc: dict[str, Any] = {}
    srgb = srgb_colours(settings)
    # Light colours are decoded, luminances are not: they scale linear light (measured: decoding the
    # product luminance * colour instead moves the sRGB display further from the original's
    # pictures, README "Colours in the path tracer").
    ambient = [(light.luminance, scene_colour(light.color, settings)) for light in posed.lights
               if light.type == "ambient"]
    # BOOGA's ambient term Ka*A is per material (unlit, unoccluded): the materials turn it into
    # emission given A; without ambient lights all ambient colours count zero, as in the original.
    ambient_rgb = materials.ambient_radiance(ambient) if ambient else None
    background = background_radiance(posed, settings)
    sources: dict[str, str] = {}  # shape key -> where its material comes from, for load errors
    eye = posed.camera.eye
    groups: dict[Any, dict[str, Any]] = {}
    keys: dict[Any, Any] = {}
    units: dict[tuple, Any] = {}
    for shape in posed.shapes:
        pm = shape.material
        # Equal material records give equal keys; only position-dependent textures (checker,
        # polygonmapper) depend on the owner's matrix, so other keys are computed once per record.
        cache_key = (tuple(map(id, pm.materials)) if pm is not None and not _position_dependent(pm.materials)
                     else None)
        key = keys.get(cache_key) if cache_key is not None else None
        if key is None:
            key = materials.material_key(pm)
            if cache_key is not None:
                keys[cache_key] = key
        group = groups.get(key)
        if group is None:
            group = groups[key] = {"material": pm, "meshes": [], "spheres": [], "source": _source(shape)}
        if isinstance(shape.node, n.Sphere) and not _far_sphere(shape, eye):
            group["spheres"].append((shape.node.center, shape.node.radius, shape.to_world))
            continue
        if stand_ins:
            group["meshes"].append(None)  # counted, not tessellated
            continue
        mesh, local = canonical_mesh(shape.node, settings.quality, units)
        if mesh is not None:
            group["meshes"].append((mesh, shape.to_world if local is None else shape.to_world @ local))
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for gi, (group_key, group) in enumerate(groups.items()):
        bsdf, emitter = materials.split_emitter(materials.bsdf_for(group["material"], background, ambient_rgb,
                                                                   python_plugins=settings.python_plugins, srgb=srgb))
        extra = {"emitter": emitter} if emitter else {}
        if group["meshes"]:
            if stand_ins:
                mesh = _STAND_IN
            else:
                mesh, mesh_lo, mesh_hi = _merged(group_key, group["meshes"], memo)
                lo, hi = np.minimum(lo, mesh_lo), np.maximum(hi, mesh_hi)
            desc[f"mesh_{gi}"] = {"type": "render_anim_mesh", "positions": mesh.positions, "faces": mesh.faces,
                                  "normals": mesh.normals, "bsdf": bsdf, **extra}
            sources[f"mesh_{gi}"] = group["source"]
        if group["spheres"]:
            args = (np.array([s[0] for s in group["spheres"]], dtype=float),
                    np.array([s[1] for s in group["spheres"]], dtype=float), np.array([s[2] for s in group["spheres"]]))
            if memo is None:
                centers, scales, quats = _ellipsoids(*args)
            else:
                centers, scales, quats = memo.get(("spheres", group_key, *(a.tobytes() for a in args)),
                                                  lambda args=args: _ellipsoids(*args))
            if len(centers):
                reach = scales.max(axis=1)[:, None]
                lo, hi = np.minimum(lo, (centers - reach).min(axis=0)), np.maximum(hi, (centers + reach).max(axis=0))
            # Mitsuba's dict parser first tries a (3, 3) tensor as a colour and prints nanobind
            # warnings; a group of exactly three spheres is therefore split 2 + 1.
            parts = [slice(0, 2), slice(2, 3)] if len(centers) == 3 else [slice(0, len(centers))]
            for part, sl in enumerate(parts):
                if len(centers[sl]):
                    desc[f"spheres_{gi}_{part}"] = {"type": "ellipsoids", "extent": 1.0, "centers": centers[sl],
                                                    "scales": scales[sl], "quaternions": quats[sl], "bsdf": bsdf,
                                                    **extra}
                    sources[f"spheres_{gi}_{part}"] = group["source"]
    bounds = (lo, hi) if np.all(np.isfinite(lo)) else None
    for i, light in enumerate(posed.lights):
        if light.type == "point":
            desc[f"light_{i}"] = {"type": "point", "position": light.position.tolist(),
                                  "intensity": {"type": "rgb", "value": point_light_intensity(
                                      light.luminance, scene_colour(light.color, settings), light.position, bounds)}}
    desc[SOURCES_KEY] = sources
    return desc


# Mitsuba's `ellipsoids` solve their quadratic in float32 and lose a small sphere seen from afar
# (measured, llvm: radius 0.05 at distance 5 comes out 60 % too large or is missed, radius 0.2 at
# 50 the same, radius 1 at 50 is right to 2e-4): spheres farther from the eye than this many of
# their radii are tessellated instead.
FAR_SPHERE_RATIO = 20.0


def _far_sphere(shape: Any, eye: np.ndarray) -> bool:  # a PosedShape of a sphere
    world = shape.to_world
    smallest = shape.node.radius * float(np.linalg.norm(world[:3, :3], axis=0).min())
    centre = world[:3, :3] @ np.asarray(shape.node.center, dtype=float) + world[:3, 3]
    return smallest <= 0 or float(np.linalg.norm(centre - eye)) > FAR_SPHERE_RATIO * smallest


SOURCES_KEY = "__sources__"  # in a description: shape key -> "file:line:column: material" (not loaded)


def _source(shape: Any) -> str:  # a PosedShape
    """Where a shape's material comes from, as a user finds it: the deciding texture's location,
    or the shape's own for an untextured one."""
    pm = shape.material
    if pm is not None and pm.materials:
        m = pm.materials[-1]
        return f"{m.loc}: {m.keyword}"
    return f"{shape.node.loc}: {shape.node.keyword} without a texture"


def fallback_warnings(posed: PosedScene, integrator: str = "path") -> list[str]:
    """What the materials of a posed frame render only approximately (shader programs, missing
    images; for the path tracer also reflectances clamped to [0, 1], one per material), each
    reason once: said once per run by the CLI, not per frame."""
    reasons: dict[str, None] = {}
    seen: set[tuple[int, ...]] = set()
    for shape in posed.shapes:
        pm = shape.material
        if pm is None or (key := tuple(map(id, pm.materials))) in seen:
            continue
        seen.add(key)
        reason = materials.fallback_reason(pm)
        if reason:
            reasons[reason] = None
        if integrator == "path":
            reasons.update(dict.fromkeys(materials.range_warnings(pm)))
    return list(reasons)


def resample_rows(image: np.ndarray, height: int) -> np.ndarray:
    """Linear resampling of an (H, W, C) image to `height` rows (pixel centres aligned): how a
    distorting two-angle fov reaches its requested vertical angle from a square-pixel render."""
    src = image.shape[0]
    if src == height:
        return image
    y = (np.arange(height) + 0.5) * src / height - 0.5
    y0 = np.clip(np.floor(y).astype(int), 0, src - 1)
    y1 = np.clip(y0 + 1, 0, src - 1)
    t = np.clip(y - y0, 0.0, 1.0)[:, None, None]
    return ((1 - t) * image[y0] + t * image[y1]).astype(image.dtype)


def _position_dependent(items: tuple) -> bool:
    for m in items:
        if isinstance(m, (n.Checker, n.PolygonMapper, n.Shader)):
            return True
        if isinstance(m, n.TextureList) and _position_dependent(m.items):
            return True
    return False


def load(desc: dict[str, Any], mi):  # noqa: ANN001, ANN201 - the mitsuba module in, a mitsuba Scene out
    """Build the Mitsuba scene of a description (the variant is already set). A description that
    Mitsuba refuses raises a RenderError that names the shape's material (file:line)."""
    materials.register_plugins()
    d: dict[str, Any] = {}
    for key, value in desc.items():
        if key.startswith("__"):
            continue
        if isinstance(value, dict) and "__resample__" in value:
            value = {k: v for k, v in value.items() if k != "__resample__"}
        if isinstance(value, dict) and value.get("type") == "render_anim_mesh":
            parts = {part: _load_part(mi, value[part], desc, f"{key}.{part}") for part in ("bsdf", "emitter")
                     if part in value}
            d[key] = mitsuba_mesh(mi, key, {**value, **parts})
        elif isinstance(value, dict) and value.get("type") == "ellipsoids":
            v = dict(value)
            for k in ("centers", "scales", "quaternions"):
                v[k] = mi.TensorXf(np.ascontiguousarray(v[k], dtype=np.float32))
            if "emitter" in v:
                # An emitter belongs to one shape, but Mitsuba's parser merges equal declarations of
                # Python plugins (it files them under no type, so the exception for emitters misses
                # them): the parts of a split group, or two groups of one unlit colour, would share
                # one `boogaunlit` ("An endpoint can be only be attached to a single shape").
                v["emitter"] = _load_part(mi, v["emitter"], desc, f"{key}.emitter")
            d[key] = v
        else:
            d[key] = _to_mitsuba_values(mi, value)
    try:
        scene = mi.load_dict(d)
    except RuntimeError as err:  # what Mitsuba's parser and the plugins' constructors raise
        raise RenderError(_load_error(err, desc)) from None
    materials.bind_scene(scene)
    return scene


def check_frame(posed: PosedScene, settings: RenderSettings, mi) -> None:  # noqa: ANN001 - the mitsuba module
    """Translate and load `posed` as a worker does, at 2x2 pixels and 1 sample, with stand-in
    meshes (nothing is tessellated or rendered): every shape's BSDF and emitter, every plugin's
    constructor, the sensor and the lights are built as the workers build them. A frame that cannot be loaded
    raises a RenderError naming the material's file and line where it can, so that a scene that
    would fail every frame in the workers fails once, before they start."""
    if posed.camera is None:
        raise RenderError(NO_CAMERA)
    tiny = replace(settings, resolution=(2, 2), spp=1, time_limit=None)
    try:
        scene = load(translate(posed, tiny, stand_ins=True), mi)
    except RenderError as err:
        raise RenderError(f"frame {posed.frame:g} cannot be path-traced: {err}") from None
    except Exception as err:  # noqa: BLE001 - a fault of the translation itself: said, not a traceback
        raise RenderError(f"frame {posed.frame:g} cannot be path-traced: {type(err).__name__}: {err}") from None
    del scene
    materials.release_unused_scenes()  # a scene with whitted mirrors binds itself (materials.bind_scene)


# Mitsuba's parser error: '[parser.cpp:N] At dictionary node "spheres_0_0.bsdf": failed to
# instantiate bsdf plugin of type "diffuse": <what the plugin said>'.
_NODE_ERROR = re.compile(r'At dictionary node "(?P<node>[^"]+)": failed to instantiate (?P<what>.*?plugin of type "[^"]*"): ')


def _load_error(err: Exception, desc: dict[str, Any], node: str | None = None) -> str:
    """A load error as the user reads it: which material (file:line) and what Mitsuba said, without
    the Python traceback it embeds for an error raised inside a Python plugin. `node`: the part of
    the description that was loaded on its own ("mesh_3.bsdf", "spheres_1_0.emitter"), whose
    error names only its own root."""
    text = str(err)
    matches = list(_NODE_ERROR.finditer(text))
    found = matches[-1] if matches else None  # the innermost node comes last
    cause = text[found.end():] if found else text
    if "Traceback (most recent call last)" in cause:
        lines = [line for line in cause.splitlines() if line.strip()]
        cause = re.sub(r"^\w+(Error|Exception): ", "", lines[-1].strip())
    cause = re.sub(r"^\[[\w.:]+\] ", "", cause.strip())  # the C++ source tag: "[SRGBReflectanceSpectrum] ..."
    if found is None:
        return f"{type(err).__name__}: {cause}"
    node = found["node"] if node is None else node
    source = desc.get(SOURCES_KEY, {}).get(node.split(".")[0])
    refused = f"Mitsuba refuses its {found['what']} ({node})"
    return f"{source}: {refused}: {cause}" if source else f"{refused}: {cause}"


def _to_mitsuba_values(mi, value: Any) -> Any:  # noqa: ANN001
    if isinstance(value, dict):
        return {k: (mi.ScalarTransform4f(v.tolist()) if k == "to_world" and isinstance(v, np.ndarray)
                    else _to_mitsuba_values(mi, v)) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return value.tolist()
    return value


def _load_part(mi, part: dict[str, Any], desc: dict[str, Any], node: str):  # noqa: ANN001, ANN202
    """A part of the description loaded on its own (a mesh's BSDF, one shape's emitter); `node`
    names it in the error, which Mitsuba's own text cannot (it names the part's root only)."""
    try:
        return mi.load_dict(_to_mitsuba_values(mi, part))
    except RuntimeError as err:
        raise RenderError(_load_error(err, desc, node)) from None


def mitsuba_mesh(mi, name: str, spec: dict[str, Any]):  # noqa: ANN001, ANN202
    """A mitsuba Mesh of a description's mesh; its "bsdf" and "emitter" are dicts or loaded objects."""
    positions, faces, normals = spec["positions"], spec["faces"], spec["normals"]
    props = mi.Properties()
    for part in ("bsdf", "emitter"):
        if part in spec:
            value = spec[part]
            props[part] = mi.load_dict(_to_mitsuba_values(mi, value)) if isinstance(value, dict) else value
    mesh = mi.Mesh(name, vertex_count=len(positions), face_count=len(faces), props=props,
                   has_vertex_normals=normals is not None, has_vertex_texcoords=False)
    params = mi.traverse(mesh)
    # The buffers' own types: mi.Float / mi.UInt in JIT variants, dynamic scalar arrays in scalar_rgb.
    float_buffer, index_buffer = type(params["vertex_positions"]), type(params["faces"])
    params["vertex_positions"] = float_buffer(np.ascontiguousarray(positions, dtype=np.float32).ravel())
    params["faces"] = index_buffer(np.ascontiguousarray(faces, dtype=np.uint32).ravel())
    if normals is not None:
        params["vertex_normals"] = float_buffer(np.ascontiguousarray(normals, dtype=np.float32).ravel())
    params.update()
    return mesh
