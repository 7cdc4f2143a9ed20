"""The immutable scene graph that the parser builds (one typed node per BSDL 3D keyword family).

Matrices are 4x4 float tuples, row-major, in the column-vector convention
(p_world = M @ [x, y, z, 1]): `Mat4`. BSDL writes transforms in the row-vector order (the
first one listed acts first); the builder converts when it composes them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from .errors import Loc
from .values import Value

Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]
Mat4 = tuple[float, ...]  # 16 floats, row-major, column-vector convention

IDENTITY: Mat4 = (1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0)


@dataclass(frozen=True, slots=True)
class Node:
    """Anything the parser builds: it knows its keyword (as the user wrote it) and location."""

    keyword: str
    loc: Loc


# ----------------------------------------------------------------------------------- materials


@dataclass(frozen=True, slots=True)
class Material(Node):
    """A BOOGA texture; `transform` maps object space to texture space.

    `copy_transform` is set on a checker, shader, polygonmapper or texture list used by name
    through `define`: the original copied it at each use with a copy constructor that drops the
    texture's own transforms, so its copy had only the use's transforms (booga-shading.md §5).
    --compat booga poses it with `copy_transform` as its transform; the default mode keeps
    `transform` (the definition's transforms, then the use's). None for a texture written inline."""

    transform: Mat4 = IDENTITY
    name: str | None = None
    copy_transform: Mat4 | None = None


@dataclass(frozen=True, slots=True)
class Constant(Material):
    color: Vec3 = (0.0, 0.0, 0.0)


@dataclass(frozen=True, slots=True)
class Matte(Material):
    ambient: Vec3 = (0.0, 0.0, 0.0)
    diffuse: Vec3 = (1.0, 0.0, 0.0)


@dataclass(frozen=True, slots=True)
class Phong(Material):
    ambient: Vec3 = (0.0, 0.0, 0.0)
    diffuse: Vec3 = (0.0, 0.0, 0.0)
    specular: Vec3 = (0.0, 0.0, 0.0)
    specpow: int = 0


@dataclass(frozen=True, slots=True)
class Whitted(Material):
    ambient: Vec3 = (0.0, 0.0, 0.0)
    diffuse: Vec3 = (0.0, 0.0, 0.0)
    reflectivity: float = 0.0
    transparency: float = 0.0
    refraction_index: float = 1.0


@dataclass(frozen=True, slots=True)
class Checker(Material):
    even: Material | None = None
    odd: Material | None = None


@dataclass(frozen=True, slots=True)
class TextureList(Material):
    """`texture { ... }`, and several textures on one object: applied in order."""

    items: tuple[Material, ...] = ()


@dataclass(frozen=True, slots=True)
class Shader(Material):
    """A program in BOOGA's shading language; `program` is resolved relative to the scene."""

    program: str = ""
    program_path: str | None = None
    arguments: tuple[Value, ...] = ()


@dataclass(frozen=True, slots=True)
class PolygonMapper(Material):
    image: str | None = None
    image_path: str | None = None
    xratio: float = 1.0
    yratio: float = 1.0
    beta: float = 0.0
    displacement: Vec2 = (0.0, 0.0)
    normal: Vec3 | None = None
    ambient: Vec3 = (0.0, 0.0, 0.0)
    specular: Vec3 = (0.0, 0.0, 0.0)
    specpow: int = 1
    reflectivity: float = 0.0


def materials_within(items: tuple[Material, ...]) -> list[Material]:
    """The materials `items` hold, those inside texture lists and checker cells too (each after
    its container, in order)."""
    out: list[Material] = []
    for m in items:
        out.append(m)
        if isinstance(m, TextureList):
            out.extend(materials_within(m.items))
        elif isinstance(m, Checker):
            out.extend(materials_within(tuple(x for x in (m.even, m.odd) if x is not None)))
    return out


# ------------------------------------------------------------------------------------- objects


@dataclass(frozen=True, slots=True)
class Object(Node):
    """A scene object: its own transform (relative to its parent) and its textures in order."""

    transform: Mat4 = IDENTITY
    materials: tuple[Material, ...] = ()
    name: str | None = None

    @property
    def children(self) -> tuple[Object, ...]:
        """The objects directly below this one (for traversals)."""
        return ()


@dataclass(frozen=True, slots=True)
class Primitive(Object):
    precision: float = 0.5


@dataclass(frozen=True, slots=True)
class Sphere(Primitive):
    radius: float = 1.0
    center: Vec3 = (0.0, 0.0, 0.0)


@dataclass(frozen=True, slots=True)
class Box(Primitive):
    corner1: Vec3 = (0.0, 0.0, 0.0)
    corner2: Vec3 = (1.0, 1.0, 1.0)


@dataclass(frozen=True, slots=True)
class Cylinder(Primitive):
    radius: float = 1.0
    start: Vec3 = (0.0, 0.0, 0.0)
    end: Vec3 = (0.0, 0.0, 1.0)
    closed: bool = False


@dataclass(frozen=True, slots=True)
class Cone(Primitive):
    start_radius: float = 1.0
    start: Vec3 = (0.0, 0.0, 0.0)
    end_radius: float = 0.0
    end: Vec3 = (0.0, 0.0, 1.0)
    closed: bool = False


@dataclass(frozen=True, slots=True)
class Disc(Primitive):
    radius: float = 1.0
    center: Vec3 = (0.0, 0.0, 0.0)
    normal: Vec3 = (0.0, 0.0, 1.0)


@dataclass(frozen=True, slots=True)
class Torus(Primitive):
    swept_radius: float = 1.0
    tube_radius: float = 0.25
    center: Vec3 = (0.0, 0.0, 0.0)
    normal: Vec3 = (0.0, 0.0, 1.0)


@dataclass(frozen=True, slots=True)
class Triangle(Primitive):
    vertices: tuple[Vec3, Vec3, Vec3] = ((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    normals: tuple[Vec3, Vec3, Vec3] | None = None


@dataclass(frozen=True, slots=True)
class Polygon(Primitive):
    vertices: tuple[Vec3, ...] = ()
    holes: tuple[tuple[Vec3, ...], ...] = ()


@dataclass(frozen=True, slots=True)
class PolyExtrude(Primitive):
    height: float = 1.0
    vertices: tuple[Vec3, ...] = ()
    holes: tuple[tuple[Vec3, ...], ...] = ()


@dataclass(frozen=True, slots=True)
class Text(Primitive):
    height: float = 10.0
    radius: float = 1.0
    text: str = ""
    font: str = "ROMAN"


@dataclass(frozen=True, slots=True)
class BezierCurve(Primitive):
    radius: float = 1.0
    points: tuple[Vec3, ...] = ()


@dataclass(frozen=True, slots=True)
class InterpolationCurve(Primitive):
    radius: float = 1.0
    points: tuple[Vec3, ...] = ()


@dataclass(frozen=True, slots=True)
class BezierPatch(Primitive):
    points: tuple[Vec3, ...] = ()


@dataclass(frozen=True, slots=True)
class NullObject(Primitive):
    pass


@dataclass(frozen=True, slots=True)
class Nurbs(Primitive):
    """`nurbs "curve"|"surface"` with its knots, control points and weights as written."""

    kind: str = "curve"
    uknots: tuple[float, ...] = ()
    vknots: tuple[float, ...] = ()
    vectors: tuple[float | Vec3, ...] = ()
    weights: tuple[float, ...] = ()
    evaluation: str = "basisfuns"
    diameter: float = 1.0


@dataclass(frozen=True, slots=True)
class NurbsShape(Primitive):
    """The NURBS convenience keywords (nurbscircle, nurbsline, nurbspolyline, nurbssquare,
    nurbssphere, nurbstorus, nurbsinterpolation, nurbsrevolution, nurbssweeping, nurbsswinging):
    positional parameters as written, plus their attributes and section/path curves."""

    params: tuple[Value, ...] = ()
    evaluation: str = "basisfuns"
    diameter: float = 1.0
    datapoints: tuple[Value, ...] = ()
    section: Nurbs | None = None
    path: Nurbs | None = None


# --------------------------------------------------------------------------------- aggregates


@dataclass(frozen=True, slots=True)
class Group(Object):
    """list, grid, levelOfDetail, triangleList, light-with-objects: several children."""

    items: tuple[Object, ...] = ()

    @property
    def children(self) -> tuple[Object, ...]:
        return self.items


@dataclass(frozen=True, slots=True)
class List(Group):
    pass


@dataclass(frozen=True, slots=True)
class Grid(Group):
    resolution: Vec3 = (1.0, 1.0, 1.0)


@dataclass(frozen=True, slots=True)
class LevelOfDetail(Group):
    """The ray tracer always uses the first child."""

    distances: tuple[float, ...] = ()


@dataclass(frozen=True, slots=True)
class TriangleList(Group):
    resolution: Vec3 = (1.0, 1.0, 1.0)


@dataclass(frozen=True, slots=True)
class MultiObject(Object):
    """One child replicated: (count, offset) pairs, each repeating everything before it."""

    replicas: tuple[tuple[int, Vec3], ...] = ()
    child: Object | None = None

    @property
    def children(self) -> tuple[Object, ...]:
        return (self.child,) if self.child is not None else ()


@dataclass(frozen=True, slots=True)
class Switch(Object):
    """Renders the `on` object; the `off` one is kept for interactive tools."""

    on_object: Object | None = None
    off_object: Object | None = None

    @property
    def children(self) -> tuple[Object, ...]:
        return (self.on_object,) if self.on_object is not None else ()


@dataclass(frozen=True, slots=True)
class FileProxy(Object):
    """`file "name"`: another scene file, parsed when the proxy is built (see builder)."""

    filename: str = ""
    path: str | None = None
    content: Object | None = None

    @property
    def children(self) -> tuple[Object, ...]:
        return (self.content,) if self.content is not None else ()


@dataclass(frozen=True, slots=True)
class UrlProxy(Object):
    """`url "..."`: never fetched (no network at render time); renders nothing."""

    url: str = ""


@dataclass(frozen=True, slots=True)
class Instance(Object):
    """A use of a `define`d object: own transform and textures above the shared definition."""

    definition: str = ""
    target: Object | None = None

    @property
    def children(self) -> tuple[Object, ...]:
        return (self.target,) if self.target is not None else ()


# ---------------------------------------------------------------------------- cameras, lights


@dataclass(frozen=True, slots=True)
class Viewing(Node):
    """`perspective` or `orthographic` (`keyword` says which)."""

    eye: Vec3 = (0.0, -8.0, 0.0)
    lookat: Vec3 = (0.0, 0.0, 0.0)
    up: Vec3 = (0.0, 0.0, 1.0)
    fov: tuple[float, ...] = (45.0,)
    resolution: tuple[int, int] = (512, 512)
    eyesep: float = 1.0
    name: str | None = None


@dataclass(frozen=True, slots=True)
class Camera(Object):
    viewing: Viewing | None = None
    background: Vec3 = (0.0, 0.0, 0.0)
    on: bool = True


@dataclass(frozen=True, slots=True)
class Light(Object):
    """pointLight, ambientLight and the general `light` (which may carry objects)."""

    luminance: float = 1.0
    color: Vec3 = (1.0, 1.0, 1.0)
    on: bool = True


@dataclass(frozen=True, slots=True)
class PointLight(Light):
    position: Vec3 = (0.0, 0.0, 0.0)
    radius: float = 1.0


@dataclass(frozen=True, slots=True)
class AmbientLight(Light):
    pass


@dataclass(frozen=True, slots=True)
class GeneralLight(Light):
    items: tuple[Object, ...] = ()

    @property
    def children(self) -> tuple[Object, ...]:
        return self.items


# ---------------------------------------------------------------------------------- animation


@dataclass(frozen=True, slots=True)
class FunctionSpec:
    """The trailing `"fn", start, end, step` of a modelling attribute, as written."""

    name: str = "id"
    start: float = 0.0
    end: float = 1.0
    step: float = 0.0
    loc: Loc | None = None


@dataclass(frozen=True, slots=True)
class CurveRef:
    """A curve inside tumblepath/tumblecenter/tumbledirection: a nurbs curve or interpolationcurve."""

    curve: Nurbs | InterpolationCurve


@dataclass(frozen=True, slots=True)
class Action(Node):
    """`action (start, end [, times [, wait]])` with its modelling attributes as written.

    `kinds` holds every modelling attribute given (the original sets one flag each; the last
    function wins, quirk Q14): scalefactor, shearfactor, direction, alpha, morphing, cycling,
    tumblepath."""

    startframe: float = 0.0
    endframe: float = 1.0
    times: float = 1.0
    wait: float = 0.0
    kinds: tuple[str, ...] = ()
    function: FunctionSpec = field(default_factory=FunctionSpec)
    scalefactor: Vec3 | None = None
    shearfactor: Vec2 | None = None
    direction: Vec3 | None = None
    alpha: float | None = None
    morphing: float | None = None
    center: Vec3 | None = None
    axis: Vec3 | None = None
    tumblepath: CurveRef | None = None
    tumblecenter: CurveRef | None = None
    tumbledirection: CurveRef | None = None


@dataclass(frozen=True, slots=True)
class Animation(Object):
    """grow, move, shear, turn, tumble (one child), cycle (many), morph (two)."""

    on: bool = True
    actions: tuple[Action, ...] = ()
    items: tuple[Object, ...] = ()

    @property
    def children(self) -> tuple[Object, ...]:
        return self.items


# ---------------------------------------------------------------------------- building system


@dataclass(frozen=True, slots=True)
class BuildingPart(Object):
    """A keyword of the building system (building, roofs, bottoms, fronts, face items).

    Parsed and kept; turning it into geometry is later work, and commands that meet one say so."""

    params: tuple[Value, ...] = ()
    attributes: tuple[tuple[str, tuple[Value, ...]], ...] = ()
    items: tuple[Object, ...] = ()

    @property
    def children(self) -> tuple[Object, ...]:
        return self.items


# --------------------------------------------------------------------------------------- scene


@dataclass(frozen=True, slots=True)
class Scene:
    """A parsed scene: the top-level objects in order, plus what the parse reported."""

    path: str
    objects: tuple[Object, ...]
    warnings: tuple = ()
    includes: tuple[str, ...] = ()
    preprocessor: str = "cpp"
    source_bytes: int = 0
