"""A posed frame as the whitted integrator sees it: geometry for Mitsuba's ray casts, and tables of
what the original raytracer needs at a hit (booga-shading.md §3-§7).

Mitsuba only intersects (one merged mesh of every primitive: tessellations, and polyhedra around
every sphere, solved exactly afterwards); the shading is BOOGA's, evaluated by renderfarm.frame.whitted
from these tables, indexed by *primitive* (one BSDL primitive = one entry, however many faces it
was tessellated into) and by *texture node* (the texture tree that colours a primitive, flattened:
checkers point to their children). Pure numpy, like translate; `load` builds the Mitsuba scene.

Normals are BOOGA's own functions of the hit point (§4.1), not the tessellation's: the mesh only
decides where a ray hits, the tables decide the normal there (a sphere's unit(p - centre), a
cylinder's cap normal within 1e-5 of its ends, a box face by the nearest plane, ...).
"""

from __future__ import annotations

import functools
import math
import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bsdl import nodes as n
from bsdl.errors import Loc
from bsdl.pose import PosedScene
from materials.images import load_rgb
from renderfarm.errors import RenderError

from .geometry import MeshData, merge, tessellate, text_layout
from .translate import NO_CAMERA, RenderSettings, canonical_mesh, mitsuba_mesh, resolution_of

# Normal kinds (the hit primitive's normal function, §4.1).
MESH_FLAT = 0  # the tessellated face's own normal (polyextrude faces, decompositions)
MESH_SMOOTH = 1  # the tessellation's interpolated vertex normals (NURBS, patches, text tubes)
PLANE = 2  # one local normal: disc, polygon, flat triangle
SPHERE = 3
BOX = 4
CYLINDER = 5
CONE = 6
TORUS = 7
SMOOTH_TRIANGLE = 8  # a triangle with vertex normals: barycentric blend, clamped
PARAMS = 18  # float64 parameters per primitive (the most: a smooth triangle's 3 vertices and normals)

# Texture node kinds (§7).
PASS = 0  # the incoming colour: an untextured path, a polygonmapper without an image
CONSTANT = 1
MATTE = 2
PHONG = 3
WHITTED = 4
CHECKER = 5
LIGHT = 6  # a point light's sphere: white, unlit (§7.9)
MAPPER = 7  # polygonmapper with a readable image (§7.7)
SHADER = 8  # a BSL program (bsl-reference.md); children[0]: the textures before it, its incoming colour
# A mapper's own parameters (TextureTable.extra): xratio, yratio, beta (radians), displacement x, y,
# the `normal` parameter (x, y, z) and whether it was given, the image's offset, width and height in
# TextureTable.texels, the owner's linear world matrix (9, row-major: n_ocs = W^T N) and whether the
# owner has no transform at all.
EXTRA = 22
# A shader's record (TextureTable.shaders, float64): the owner's world-to-object and object-to-world
# maps, the object-to-texture and texture-to-object maps (3 x 4 each), the owner's bounding-box
# centre in its own coordinates, whether the owner and the texture have transforms, the program's
# index in TextureTable.programs.
SHADER_MAPS, SHADER_CENTRE, SHADER_FLAGS, SHADER_PROGRAM = 0, 48, 51, 53
SHADER_RECORD = 54

# Curved primitives are tessellated this much finer than the path tracer's default, so that the
# flat facets stay well under a tenth of a pixel from the true surface at the oracle's sizes
# (a 48-gon's chord error is 0.2 % of the radius; 192 segments: 0.013 %).
ROUND_QUALITY = 4.0
ROUND = (n.Cylinder, n.Cone, n.Torus, n.Disc)


@dataclass(slots=True)
class TextureTable:
    """The texture nodes: per node its kind, BOOGA's coefficients (float32 like its Color class)
    and, for checkers, the children and the world-to-texture-space matrix (3 x 4, float64)."""

    kind: list[int] = field(default_factory=list)
    ambient: list[tuple[float, float, float]] = field(default_factory=list)
    diffuse: list[tuple[float, float, float]] = field(default_factory=list)  # constant: its colour
    specular: list[tuple[float, float, float]] = field(default_factory=list)
    scalars: list[tuple[float, float, float, float]] = field(default_factory=list)  # specpow, kr, kt, eta
    children: list[tuple[int, int]] = field(default_factory=list)  # checker: even, odd
    to_texture: list[np.ndarray] = field(default_factory=list)  # checker: world -> texture space; mapper: -> owner's
    extra: list[np.ndarray] = field(default_factory=list)  # mapper: EXTRA values
    texels: list[np.ndarray] = field(default_factory=list)  # mapper images, bottom row first, flattened RGB
    shaders: dict[int, np.ndarray] = field(default_factory=dict)  # node -> its SHADER_RECORD values
    programs: list = field(default_factory=list)  # the compiled BSL programs (materials.bsl.Compiled)
    centres: dict[tuple, np.ndarray] = field(default_factory=dict)  # owner key -> bounding-box centre (world)
    _memo: dict = field(default_factory=dict)

    def add(self, kind: int, *, ambient=(0.0, 0.0, 0.0), diffuse=(0.0, 0.0, 0.0), specular=(0.0, 0.0, 0.0),  # noqa: ANN001
            specpow: float = 0.0, kr: float = 0.0, kt: float = 0.0, eta: float = 1.0,
            children: tuple[int, int] = (0, 0), to_texture: np.ndarray | None = None,
            extra: np.ndarray | None = None) -> int:
        """Append a node; its index."""
        self.kind.append(kind)
        self.ambient.append(tuple(ambient))
        self.diffuse.append(tuple(diffuse))
        self.specular.append(tuple(specular))
        self.scalars.append((specpow, kr, kt, eta))
        self.children.append(children)
        self.to_texture.append(np.eye(4)[:3] if to_texture is None else to_texture[:3])
        self.extra.append(np.zeros(EXTRA) if extra is None else extra)
        return len(self.kind) - 1

    def arrays(self) -> dict[str, np.ndarray]:
        """The table as flat numpy arrays (colours float32, matrices float64)."""
        return {"kind": np.array(self.kind, dtype=np.uint32),
                "ambient": np.array(self.ambient, dtype=np.float32), "diffuse": np.array(self.diffuse, dtype=np.float32),
                "specular": np.array(self.specular, dtype=np.float32),
                "scalars": np.array(self.scalars, dtype=np.float32),
                "children": np.array(self.children, dtype=np.uint32),
                "to_texture": np.array(self.to_texture, dtype=np.float64),
                "extra": np.array(self.extra, dtype=np.float64),
                "texels": (np.concatenate(self.texels) if self.texels else np.zeros(3)).astype(np.float32),
                "shaders": self._shader_records()}

    def _shader_records(self) -> np.ndarray:
        records = np.zeros((len(self.kind) if self.shaders else 1, SHADER_RECORD))
        for node, record in self.shaders.items():
            records[node] = record
        return records


# The node every untextured path resolves to, and the light spheres' node.
PASS_NODE, LIGHT_NODE = 0, 1


def _new_textures() -> TextureTable:
    table = TextureTable()
    table.add(PASS)
    table.add(LIGHT)
    return table


def _texture_node(table: TextureTable, items: tuple[n.Material, ...], to_owner: np.ndarray,
                  owner_to_world: np.ndarray) -> int:
    """The node of the texture that decides the colour of `items` (each overwrites the colour, so
    the last one that is not a pass-through wins, §5), checkers resolved recursively; `to_owner`
    is the texture-to-owner matrix of the textures' container."""
    for i in range(len(items) - 1, -1, -1):
        m = items[i]
        if isinstance(m, n.TextureList):
            node = _texture_node(table, m.items, to_owner @ np.array(m.transform, dtype=float).reshape(4, 4),
                                 owner_to_world)
            if node != PASS_NODE:
                return node
        elif isinstance(m, n.Shader):
            node = _shader(table, m, items[:i], to_owner, owner_to_world)
            if node != PASS_NODE:
                return node
        elif isinstance(m, n.PolygonMapper):
            node = _mapper(table, m, owner_to_world)
            if node != PASS_NODE:
                return node
        else:
            return _leaf(table, m, to_owner @ np.array(m.transform, dtype=float).reshape(4, 4), owner_to_world)
    return PASS_NODE


def _mapper(table: TextureTable, m: n.PolygonMapper, owner_to_world: np.ndarray) -> int:
    """A polygonmapper's node (PASS_NODE without a readable image: it passes the colour through).
    It maps in its carrier's object space; its own transforms are never used (§7.7)."""
    if not (m.image_path and os.path.isfile(m.image_path)):
        return PASS_NODE
    key = (id(m), owner_to_world.tobytes())
    if key in table._memo:
        return table._memo[key]
    try:
        image = load_rgb(m.image_path)
    except (OSError, ValueError, RuntimeError) as err:
        raise RenderError(f"{m.loc}: cannot read the polygonmapper image {m.image}: {err}") from None
    height, width = image.shape[:2]
    offset = sum(len(t) for t in table.texels) // 3
    table.texels.append(np.ascontiguousarray(image[::-1]).reshape(-1))  # BOOGA's row 0 is the bottom
    extra = np.zeros(EXTRA)
    extra[0:5] = m.xratio, m.yratio, math.radians(m.beta), *m.displacement
    if m.normal is not None:
        extra[5:8], extra[8] = _unit(np.array(m.normal, dtype=float)), 1.0
    extra[9:12] = offset, width, height
    extra[12:21] = owner_to_world[:3, :3].ravel()
    extra[21] = float(np.array_equal(owner_to_world, np.eye(4)))
    node = table.add(MAPPER, ambient=m.ambient, specular=m.specular, specpow=float(m.specpow), kr=m.reflectivity,
                     to_texture=np.linalg.inv(owner_to_world), extra=extra)
    table._memo[key] = node
    return node


def _shader(table: TextureTable, m: n.Shader, before: tuple[n.Material, ...], to_owner: np.ndarray,
            owner_to_world: np.ndarray) -> int:
    """A shader program's node (PASS_NODE where its file is missing: bsl-reference §10's
    recommendation, report and skip; the builder has warned). The textures before it on the same
    object give its incoming colour, where it reads one."""
    if not m.program_path:
        return PASS_NODE
    texture_to_owner = to_owner @ np.array(m.transform, dtype=float).reshape(4, 4)
    key = ("shader", id(m), texture_to_owner.tobytes(), owner_to_world.tobytes(), tuple(map(id, before)))
    if key in table._memo:
        return table._memo[key]
    program = load_shader(m)
    incoming = _texture_node(table, before, to_owner, owner_to_world) if program.reads_col and before else PASS_NODE
    record = np.zeros(SHADER_RECORD)
    world_to_owner, owner_to_texture = np.linalg.inv(owner_to_world), np.linalg.inv(texture_to_owner)
    for k, matrix in enumerate((world_to_owner, owner_to_world, owner_to_texture, texture_to_owner)):
        record[SHADER_MAPS + 12 * k:SHADER_MAPS + 12 * (k + 1)] = matrix[:3].ravel()
    centre = table.centres.get(_owner_key(owner_to_world))
    if centre is not None:
        record[SHADER_CENTRE:SHADER_CENTRE + 3] = (world_to_owner @ np.append(centre, 1.0))[:3]
    record[SHADER_FLAGS] = float(not np.array_equal(owner_to_world, np.eye(4)))
    record[SHADER_FLAGS + 1] = float(not np.array_equal(texture_to_owner, np.eye(4)))
    index = next((i for i, known in enumerate(table.programs) if known is program), None)
    if index is None:
        index = len(table.programs)
        table.programs.append(program)
    record[SHADER_PROGRAM] = index
    node = table.add(SHADER, children=(incoming, 0))
    table.shaders[node] = record
    table._memo[key] = node
    return node


def load_shader(m: n.Shader) -> Any:
    """The compiled program of a shader texture (materials.bsl.Compiled), its nested programs and
    images looked up beside it, then in the working directory; a program that cannot be compiled
    is a RenderError with the .bsl position and the scene line that uses it."""
    from materials import bsl
    from materials.mapping import load_shader_program

    try:
        return load_shader_program(m)  # the path tracer's loader: one search path, one cache entry
    except bsl.BSLError as err:
        raise RenderError(err.format()) from None
    except OSError as err:
        raise RenderError(f"{m.loc}: cannot read the shader program {m.program}: {err}") from None


def _owner_key(owner_to_world: np.ndarray) -> bytes:
    return owner_to_world.tobytes()


def _leaf(table: TextureTable, m: n.Material, to_owner: np.ndarray, owner_to_world: np.ndarray) -> int:
    if isinstance(m, n.Checker):
        # Every checker of every owner matrix is its own node (the texture space differs).
        key = (id(m), to_owner.tobytes(), owner_to_world.tobytes())
        if key not in table._memo:
            even = PASS_NODE if m.even is None else _texture_node(table, (m.even,), to_owner, owner_to_world)
            odd = PASS_NODE if m.odd is None else _texture_node(table, (m.odd,), to_owner, owner_to_world)
            table._memo[key] = table.add(CHECKER, children=(even, odd),
                                         to_texture=np.linalg.inv(owner_to_world @ to_owner))
        return table._memo[key]
    key = id(m)
    if key in table._memo:
        return table._memo[key]
    if isinstance(m, n.Constant):
        node = table.add(CONSTANT, diffuse=m.color)
    elif isinstance(m, n.Matte):
        node = table.add(MATTE, ambient=m.ambient, diffuse=m.diffuse)
    elif isinstance(m, n.Phong):
        node = table.add(PHONG, ambient=m.ambient, diffuse=m.diffuse, specular=m.specular, specpow=float(m.specpow))
    elif isinstance(m, n.Whitted):
        node = table.add(WHITTED, ambient=m.ambient, diffuse=m.diffuse, kr=m.reflectivity, kt=m.transparency,
                         eta=m.refraction_index)
    else:
        node = PASS_NODE
    table._memo[key] = node
    return node


@dataclass(slots=True)
class Camera:
    """BOOGA's view (§2): eye, the screen basis n, u, v, the pixel steps and the projection."""

    orthographic: bool
    eye: np.ndarray
    forward: np.ndarray
    step_u: np.ndarray  # one pixel to the right, ΔU
    step_v: np.ndarray  # one pixel up, ΔV
    width: int
    height: int
    background: tuple[float, float, float]


def booga_camera(posed: PosedScene, settings: RenderSettings) -> Camera:
    """The camera of §2.2: horizontal fov h; the vertical one as given when two were given, else
    derived at the rendered resolution for square pixels."""
    cam = posed.camera
    if cam is None:
        raise RenderError(NO_CAMERA)
    width, height = resolution_of(posed, settings)
    h, v = cam.fov_deg
    if not cam.fov_explicit:
        v = 2.0 * math.degrees(math.atan(height * math.tan(math.radians(h) / 2.0) / width))
    frame = cam.to_world  # columns u, v, n, eye
    u, up, forward, eye = frame[:3, 0], frame[:3, 1], frame[:3, 2], frame[:3, 3]
    step_u = (2.0 * math.tan(math.radians(h) / 2.0) / width) * u
    step_v = (2.0 * math.tan(math.radians(v) / 2.0) / height) * up
    return Camera(cam.type == "orthographic", eye.copy(), forward.copy(), step_u, step_v, width, height,
                  tuple(float(c) for c in cam.background))


@dataclass(slots=True)
class Lights:
    """The point lights that are on (illumination, §6.2) and the ambient sum A (§6.1)."""

    positions: np.ndarray  # (L, 3) float64
    intensities: np.ndarray  # (L, 3) float32: f32(colour) * f32(luminance)
    radii: np.ndarray  # (L,) float64: the spheres' radii, for the shadow test
    ambient: np.ndarray  # (3,) float32


def booga_lights(posed: PosedScene) -> Lights:
    """Colour times luminance per light, as float32 products; no falloff of any kind."""
    positions, intensities, radii = [], [], []
    ambient = np.zeros(3, dtype=np.float32)
    for light in posed.lights:
        intensity = np.asarray(light.color, dtype=np.float32) * np.float32(light.luminance)
        if light.type == "ambient":
            ambient = ambient + intensity
        elif light.type == "point":
            positions.append(light.position)
            intensities.append(intensity)
            radii.append(float(light.radius if light.radius is not None else 1.0))
    return Lights(np.array(positions, dtype=np.float64).reshape(-1, 3),
                  np.array(intensities, dtype=np.float32).reshape(-1, 3),
                  np.array(radii, dtype=np.float64), ambient.astype(np.float32))


@dataclass(slots=True)
class BoogaScene:
    """Everything the whitted integrator needs for one posed frame (see the module docstring).

    Primitive tables are indexed by primitive number; `mesh_prim` maps each face of the merged
    mesh to its primitive."""

    camera: Camera
    lights: Lights
    mesh: Any  # MeshData of every primitive, in world space (None: no faces)
    mesh_prim: np.ndarray  # (faces,) uint32
    prim_kind: np.ndarray  # (P,) uint32
    prim_texture: np.ndarray  # (P,) uint32: the root texture node
    prim_to_local: np.ndarray  # (P, 12) float64: the inverse world matrix's top 3 rows
    prim_params: np.ndarray  # (P, PARAMS) float64, per kind (see _params)
    prim_normalise: np.ndarray  # (P,) bool: False where no transform is on the path (§4)
    textures: dict[str, np.ndarray]
    programs: list = field(default_factory=list)  # the shaders' compiled programs, by SHADER_PROGRAM


def _unit(v: np.ndarray) -> np.ndarray:
    length = float(np.linalg.norm(v))
    return v / length if length >= 1e-5 else v


def _polygon_normal(vertices: np.ndarray) -> np.ndarray:
    """unit(sum (v_i - m) x (v_i+1 - m)), m the vertices' mean: the vertex order's right-hand
    normal; (0, 0, 1) when it vanishes."""
    d = vertices - vertices.mean(axis=0)
    total = np.cross(d, np.roll(d, -1, axis=0)).sum(axis=0)
    return total / np.linalg.norm(total) if np.linalg.norm(total) > 0 else np.array([0.0, 0.0, 1.0])


def _smooth_triangle(node: n.Triangle) -> np.ndarray:
    """Vertices and unit vertex normals, with vertices 1 and 2 swapped (normals too) when the
    normals' average points more than 120 degrees away from the geometric normal (§4.1)."""
    v = np.array(node.vertices, dtype=float)
    normals = np.array([_unit(np.array(x, dtype=float)) for x in node.normals])
    geometric = _unit(np.cross(v[1] - v[0], v[2] - v[0]))
    if np.linalg.norm(geometric + normals.mean(axis=0)) < 1.0:
        v[[0, 1]], normals[[0, 1]] = v[[1, 0]], normals[[1, 0]]
    return np.concatenate([v.ravel(), normals.ravel()])


def _params(node: n.Object) -> tuple[int, np.ndarray]:
    """The primitive's normal kind and its parameters in its own coordinates:
    SPHERE centre, radius; BOX corner1, corner2; CYLINDER start, end; CONE apex, unit axis (apex to the
    large end), large-end distance H, large radius R, small-end fraction d; TORUS centre, unit axis,
    swept radius; PLANE the unit normal; SMOOTH_TRIANGLE vertices and normals."""
    p = np.zeros(PARAMS)
    if isinstance(node, n.Sphere):
        p[:3], p[3] = node.center, node.radius
        return SPHERE, p
    if isinstance(node, n.Box):
        p[:3], p[3:6] = node.corner1, node.corner2
        return BOX, p
    if isinstance(node, n.Cylinder):
        p[:3], p[3:6] = node.start, node.end
        return CYLINDER, p
    if isinstance(node, n.Cone):
        s, e = np.array(node.start, float), np.array(node.end, float)
        r0, r1 = float(node.start_radius), float(node.end_radius)
        if r0 < r1:
            s, e, r0, r1 = e, s, r1, r0  # start at the large end
        length = float(np.linalg.norm(e - s))
        axis = (s - e) / length  # from the small end towards the large one
        height = length * r0 / (r0 - r1) if r0 > r1 else 1e30  # apex to the large end
        apex = s - axis * height
        p[:3], p[3:6], p[6], p[7], p[8] = apex, axis, height, r0, 1.0 - length / height
        return CONE, p
    if isinstance(node, n.Torus):
        p[:3], p[3:6], p[6] = node.center, _unit(np.array(node.normal, float)), node.swept_radius
        return TORUS, p
    if isinstance(node, n.Disc):
        p[:3], p[3:6] = _unit(np.array(node.normal, float)), node.center
        return PLANE, p
    if isinstance(node, n.Triangle):
        if node.normals is not None:
            return SMOOTH_TRIANGLE, _smooth_triangle(node)
        v = np.array(node.vertices, dtype=float)
        p[:3], p[3:6] = _unit(np.cross(v[1] - v[0], v[2] - v[0])), v[0]
        return PLANE, p
    if isinstance(node, n.Polygon) and len(node.vertices):
        # (With holes or more than 40 vertices BOOGA draws triangles whose vertex normals all
        # are the polygon's normal: the same.)
        v = np.array(node.vertices, dtype=float)
        p[:3], p[3:6] = _polygon_normal(v), v.mean(axis=0)
        return PLANE, p
    if isinstance(node, (n.PolyExtrude,)):
        return MESH_FLAT, p
    return MESH_SMOOTH, p


@functools.lru_cache(maxsize=1)
def _bounding_sphere() -> Any:
    """A coarse polyhedron around the unit sphere (its faces' planes at distance >= 1): what
    Mitsuba intersects for a sphere; the hit is then solved exactly in float64 (whitted's
    `_exact_spheres`). Mitsuba's own `ellipsoids` are float32 quadratics that lose the surface of
    a small sphere seen from afar (radius 0.2 at distance 50: 60 % off), and its `sphere` shapes
    are slow by the thousand in llvm. Circumscribed, the polyhedron is entered by every ray that
    meets the sphere; the few that pass its corners and miss the sphere are cast on."""
    unit = tessellate(n.Sphere("sphere", Loc("<unit sphere>", 0, 0), radius=1.0), 0.5)
    p = unit.positions[unit.faces]
    normals = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    lengths = np.linalg.norm(normals, axis=1)
    keep = lengths > 1e-12
    distance = np.abs(np.einsum("ij,ij->i", normals[keep], p[keep, 0])) / lengths[keep]
    scale = (1.0 + 1e-6) / float(distance.min())
    return MeshData(unit.positions * scale, unit.faces, unit.normals)


def _placed(centre: Any, radius: float) -> np.ndarray:
    m = np.diag([radius, radius, radius, 1.0])
    m[:3, 3] = centre
    return m


class _Primitives:
    """The primitive tables and the geometry for Mitsuba, filled one primitive at a time."""

    def __init__(self, settings: RenderSettings) -> None:
        self.quality = settings.quality
        self.units: dict[tuple, Any] = {}
        self.meshes: list[tuple[Any, np.ndarray]] = []
        self.mesh_owner: list[int] = []
        self.kinds: list[int] = []
        self.roots: list[int] = []
        self.to_local: list[np.ndarray] = []
        self.params: list[np.ndarray] = []
        self.normalise: list[bool] = []

    def add(self, node: n.Object, world: np.ndarray, root: int) -> None:
        """One primitive; a text becomes the cylinders and spheres of its strokes, as in BOOGA
        (§3: the hit primitive, and with it the normal, is the glyph's cylinder or sphere)."""
        if isinstance(node, n.NullObject):
            return
        if isinstance(node, n.Text):
            starts, ends, joints, radius, _ = text_layout(node)
            for a, b in zip(starts, ends, strict=True):
                if np.linalg.norm(b - a) > 1e-12 * max(radius, 1.0):
                    self.add(n.Cylinder("cylinder", node.loc, radius=radius, start=tuple(a), end=tuple(b)), world, root)
            for c in joints:
                self.add(n.Sphere("sphere", node.loc, radius=radius, center=tuple(c)), world, root)
            return
        prim = len(self.kinds)
        kind, p = _params(node)
        self.kinds.append(kind)
        self.roots.append(root)
        self.params.append(p)
        self.to_local.append(np.linalg.inv(world)[:3].ravel())
        self.normalise.append(not np.array_equal(world, np.eye(4)))
        if isinstance(node, n.Sphere):
            if node.radius > 0:
                self.meshes.append((_bounding_sphere(), world @ _placed(node.center, node.radius)))
                self.mesh_owner.append(prim)
            return
        # Only the analytic round primitives get finer: curves' thin tubes stay sub-pixel at any
        # fineness, and 16x their triangles cost seconds of BVH build.
        quality = max(self.quality, ROUND_QUALITY) if isinstance(node, ROUND) else self.quality
        mesh, local = canonical_mesh(node, quality, self.units)
        if mesh is not None:
            self.meshes.append((mesh, world if local is None else world @ local))
            self.mesh_owner.append(prim)

    def mesh(self) -> tuple[Any, np.ndarray]:
        """The merged mesh (None: no faces) and its face-to-primitive table."""
        if not self.meshes:
            return None, np.zeros(0, np.uint32)
        mesh = merge(self.meshes)
        # merge() lists copies of one tessellation together, groups in order of first appearance.
        groups: dict[int, list[int]] = {}
        for i, (m, _) in enumerate(self.meshes):
            groups.setdefault(id(m), []).append(i)
        order = [i for members in groups.values() for i in members]
        owner = np.repeat(np.array([self.mesh_owner[i] for i in order], dtype=np.uint32),
                          [len(self.meshes[i][0].faces) for i in order])
        if len(mesh.faces) != len(owner):
            raise AssertionError("merge changed the face count")  # merge keeps every face, in order
        return (mesh if len(mesh.faces) else None), owner


def texture_table(posed: PosedScene) -> tuple[TextureTable, list[int]]:
    """The texture nodes of a frame and each shape's root node (its images read): what of a
    frame can fail without building its geometry (the job checks the first frame with it)."""
    textures = _new_textures()
    # getuv's centre (bsl-reference §9.6): the bounding box of everything a texture's owner holds.
    boxes: dict[bytes, list] = {}
    for shape in posed.shapes:
        if shape.material is not None and any(isinstance(m, n.Shader) for m in n.materials_within(shape.material.materials)):
            boxes.setdefault(_owner_key(shape.material.owner_to_world), []).append(shape.bbox)
    for key, found in boxes.items():
        low = np.min([b[0] for b in found], axis=0)
        high = np.max([b[1] for b in found], axis=0)
        textures.centres[key] = (low + high) / 2.0
    roots = [PASS_NODE if (pm := shape.material) is None
             else _texture_node(textures, pm.materials, np.eye(4), pm.owner_to_world) for shape in posed.shapes]
    return textures, roots


def booga_scene(posed: PosedScene, settings: RenderSettings) -> BoogaScene:
    """The tables and geometry of one posed frame."""
    camera = booga_camera(posed, settings)
    textures, roots = texture_table(posed)
    prims = _Primitives(settings)
    for shape, root in zip(posed.shapes, roots, strict=True):
        prims.add(shape.node, shape.to_world, root)
    # Every point light's sphere: drawn white, seen in mirrors and blocking shadow rays, whether
    # the light is on or off (§6.2, §11.5); it moves with the transforms above the light.
    for sphere in posed.light_spheres:
        prims.add(n.Sphere("sphere", sphere.loc, radius=float(sphere.radius), center=tuple(sphere.position)),
                  sphere.to_world, LIGHT_NODE)
    mesh, mesh_prim = prims.mesh()
    count = len(prims.kinds)
    return BoogaScene(
        camera, booga_lights(posed), mesh, mesh_prim,
        np.array(prims.kinds, dtype=np.uint32), np.array(prims.roots, dtype=np.uint32),
        np.array(prims.to_local, dtype=np.float64).reshape(count, 12),
        np.array(prims.params, dtype=np.float64).reshape(count, PARAMS),
        np.array(prims.normalise, dtype=bool), textures.arrays(), textures.programs)


def load_geometry(scene: BoogaScene, mi) -> Any:  # noqa: ANN001
    """The Mitsuba scene of the frame's geometry, for ray casts only (no BSDFs, emitters or sensor
    matter); its one shape's faces are `scene.mesh_prim`'s."""
    desc: dict[str, Any] = {"type": "scene"}
    if scene.mesh is not None:
        desc["mesh"] = mitsuba_mesh(mi, "mesh", {"positions": scene.mesh.positions, "faces": scene.mesh.faces,
                                          "normals": scene.mesh.normals, "bsdf": {"type": "diffuse"}})
    return mi.load_dict(desc)
