"""PosedScene -> a Mitsuba scene description (a plain dict; meshes as numpy arrays).

`translate` is pure numpy (no Mitsuba import), so its output can be inspected and tested;
`load` turns the description into a Mitsuba scene. Scenes of many objects stay fast because we
build the geometry ourselves (mitsuba-notes 2c, 2d): one merged mesh per material and one
`ellipsoids` shape per material for all spheres, instead of one Mitsuba shape per object.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

import materials
from bsdl import nodes as n
from bsdl.pose import PosedCamera, PosedScene

from . import RenderError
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

    def fingerprint(self) -> dict[str, Any]:
        return {"spp": self.spp, "max_depth": self.max_depth, "resolution": self.resolution, "seed": self.seed,
                "quality": self.quality, "compat": self.compat, "python_plugins": self.python_plugins}


def resolution_of(posed: PosedScene, settings: RenderSettings) -> tuple[int, int]:
    if settings.resolution is not None:
        return settings.resolution
    if posed.camera is None:
        raise RenderError("the scene has no camera that is on (the original: 'camera declaration missing')")
    return posed.camera.resolution


def _sensor(cam: PosedCamera, width: int, height: int, settings: RenderSettings,
            warnings: list[str]) -> dict[str, Any]:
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
    if cam.type == "orthographic":
        half_w = math.tan(math.radians(h) / 2.0)
        half_h = math.tan(math.radians(v) / 2.0)
        # Mitsuba's orthographic view spans x in [-1, 1] and y in [-H/W, H/W] before scaling.
        m = m @ np.diag([half_w, half_h * width / height, 1.0, 1.0])
        return {"type": "orthographic", "to_world": m, "film": film, "sampler": sampler}
    if abs(v - derived_v) > 1e-6:
        # Mitsuba's perspective camera refuses a scaled camera-to-world transform, so a
        # distorting pair of angles cannot be expressed; say so rather than render it silently.
        warnings.append(f"fov ({h:g}, {v:g}) distorts the image; Mitsuba cannot render non-square pixels, "
                        f"so the vertical fov is {derived_v:.4g} (derived from {h:g} and {width}x{height})")
    return {"type": "perspective", "fov": h, "fov_axis": "x", "to_world": m, "film": film, "sampler": sampler,
            "near_clip": 1e-3, "far_clip": 1e7}


def scene_bounds(posed: PosedScene) -> tuple[np.ndarray, np.ndarray] | None:
    """World AABB of all shapes (for the light calibration)."""
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for s in posed.shapes:
        a, b = s.bbox
        lo, hi = np.minimum(lo, a), np.maximum(hi, b)
    return (lo, hi) if np.all(np.isfinite(lo)) else None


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


def _quaternion(r: np.ndarray) -> list[float]:
    """Unit quaternion (x, y, z, w) of a rotation matrix."""
    t = np.trace(r)
    if t > 0:
        s = math.sqrt(t + 1.0) * 2
        return [(r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, 0.25 * s]
    i = int(np.argmax(np.diag(r)))
    j, k = (i + 1) % 3, (i + 2) % 3
    s = math.sqrt(1.0 + r[i, i] - r[j, j] - r[k, k]) * 2
    q = [0.0, 0.0, 0.0, 0.0]
    q[i] = 0.25 * s
    q[j] = (r[j, i] + r[i, j]) / s
    q[k] = (r[k, i] + r[i, k]) / s
    q[3] = (r[k, j] - r[j, k]) / s
    return q


def _ellipsoid(shape_node: n.Sphere, world: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[float]] | None:
    """A sphere under any affine map is an ellipsoid: centre, semi-axes and rotation from the SVD
    of the linear part (so grown, sheared and non-uniformly scaled spheres stay analytic)."""
    linear = world[:3, :3] * shape_node.radius
    u, sigma, vt = np.linalg.svd(linear)
    if sigma.min() < 1e-12:
        return None
    if np.linalg.det(u) < 0:
        u[:, 2] *= -1
    center = (world @ np.array([*shape_node.center, 1.0]))[:3]
    return center, sigma, _quaternion(u)


def translate(posed: PosedScene, settings: RenderSettings) -> dict[str, Any]:
    """The scene description for one posed frame (see the module docstring)."""
    if posed.camera is None:
        raise RenderError("the scene has no camera that is on (the original: 'camera declaration missing')")
    width, height = resolution_of(posed, settings)
    warnings: list[str] = []
    desc: dict[str, Any] = {
        "type": "scene",
        # No hide_emitters and no environment: BOOGA's background is only what missing camera
        # rays show, composited over the alpha afterwards (materials' contract).
        "integrator": {"type": "path", "max_depth": settings.max_depth},
        "sensor": _sensor(posed.camera, width, height, settings, warnings),
    }
    bounds = scene_bounds(posed)
    ambient = []
    for i, light in enumerate(posed.lights):
        if light.type == "point":
            desc[f"light_{i}"] = {"type": "point", "position": light.position.tolist(),
                                  "intensity": {"type": "rgb", "value": point_light_intensity(
                                      light.luminance, light.color, light.position, bounds)}}
        elif light.type == "ambient":
            ambient.append((light.luminance, light.color))
    # BOOGA's ambient term Ka*A is per material (unlit, unoccluded): the materials turn it into
    # emission given A; without ambient lights all ambient colours count zero, as in the original.
    ambient_rgb = materials.ambient_radiance(ambient) if ambient else None
    background = posed.camera.background
    groups: dict[Any, dict[str, Any]] = {}
    for shape in posed.shapes:
        key = materials.material_key(shape.material)
        group = groups.get(key)
        if group is None:
            group = groups[key] = {"material": shape.material, "meshes": [], "spheres": []}
        if isinstance(shape.node, n.Sphere):
            e = _ellipsoid(shape.node, shape.to_world)
            if e is not None:
                group["spheres"].append(e)
            continue
        mesh = tessellate(shape.node, settings.quality)
        if mesh is not None:
            group["meshes"].append((mesh, shape.to_world))
    for gi, group in enumerate(groups.values()):
        bsdf, emitter = materials.split_emitter(materials.bsdf_for(group["material"], background, ambient_rgb,
                                                                         python_plugins=settings.python_plugins))
        extra = {"emitter": emitter} if emitter else {}
        if group["meshes"]:
            mesh: MeshData = merge(group["meshes"])
            desc[f"mesh_{gi}"] = {"type": "render_anim_mesh", "positions": mesh.positions, "faces": mesh.faces,
                                  "normals": mesh.normals, "bsdf": bsdf, **extra}
        spheres = group["spheres"]
        # Mitsuba's dict parser first tries a (3, 3) tensor as a colour and prints nanobind
        # warnings; a group of exactly three spheres is therefore split 2 + 1.
        for part, chunk in enumerate([spheres[:2], spheres[2:]] if len(spheres) == 3 else [spheres]):
            if chunk:
                desc[f"spheres_{gi}_{part}"] = {
                    "type": "ellipsoids", "extent": 1.0, "centers": np.array([s[0] for s in chunk]),
                    "scales": np.array([s[1] for s in chunk]), "quaternions": np.array([s[2] for s in chunk]),
                    "bsdf": bsdf, **extra}
        reason = materials.fallback_reason(group["material"])
        if reason:
            warnings.append(reason)
    desc["__warnings__"] = warnings
    return desc


def load(desc: dict[str, Any], mi):  # noqa: ANN001, ANN201 - the mitsuba module in, a mitsuba Scene out
    """Build the Mitsuba scene of a description (the variant is already set)."""
    materials.register_plugins()
    d: dict[str, Any] = {}
    for key, value in desc.items():
        if key.startswith("__"):
            continue
        if isinstance(value, dict) and value.get("type") == "render_anim_mesh":
            d[key] = _mesh(mi, key, value)
        elif isinstance(value, dict) and value.get("type") == "ellipsoids":
            v = dict(value)
            for k in ("centers", "scales", "quaternions"):
                v[k] = mi.TensorXf(np.ascontiguousarray(v[k], dtype=np.float32))
            d[key] = v
        else:
            d[key] = _to_mitsuba_values(mi, value)
    return mi.load_dict(d)


def _to_mitsuba_values(mi, value: Any) -> Any:  # noqa: ANN001
    if isinstance(value, dict):
        return {k: (mi.ScalarTransform4f(v.tolist()) if k == "to_world" and isinstance(v, np.ndarray)
                    else _to_mitsuba_values(mi, v)) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return value.tolist()
    return value


def _mesh(mi, name: str, spec: dict[str, Any]):  # noqa: ANN001, ANN202
    positions, faces, normals = spec["positions"], spec["faces"], spec["normals"]
    props = mi.Properties()
    props["bsdf"] = mi.load_dict(_to_mitsuba_values(mi, spec["bsdf"]))
    if "emitter" in spec:
        props["emitter"] = mi.load_dict(_to_mitsuba_values(mi, spec["emitter"]))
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
