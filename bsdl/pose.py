"""pose(scene, frame) -> PosedScene: the flat, posed scene the renderer sees at one frame.

Pure: the result depends only on the scene, the frame and the mode; nothing is carried from one
frame to the next (the original mutated its tree and its default centres lagged a frame).
Inner animations are evaluated before an outer one needs their bounding box.

Two ways to the same pose, over the one traversal of bsdl.traverse: the walker (`_Poser`, here)
evaluates each node at the frame and does everything; the plan (bsdl.plan) compiles a scene once
and poses every frame with array operations, for all but cycle, morph and tumble nodes, default
centres of animated children and --compat booga. Both give the same records and the same world
matrices (bit for bit: the walker evaluates move, grow, turn and shear with the plan's array
arithmetic in the default mode), hence one hash, `PosedScene.hash`.

Matrices are numpy float64 4x4 in the column-vector convention (p_world = M @ [x, y, z, 1]).
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np

from . import nodes as n
from .actions import ActionTiming, compute_ticks, tumble_parameter, tumble_timing_warnings
from .cycle import cycle_index, morph_mix, morph_weight
from .errors import BSDLLimitError, Loc
from .functions import EPSILON, ModellingFunction
from .nurbs import InterpolationCurve, NurbsCurve, NurbsError
from .plan import ActionTable, PosePlan, Unplannable
from .transforms import compose_actions, grow, move, shear, tumble, turn
from .traverse import (
    MAX_DEPTH,
    MAX_SHAPES,
    Chain,
    ChainGroups,
    Record,
    replica_offsets,
    replica_shifts,
    traverse,
    unsupported_warnings,
)

__all__ = [
    "MAX_DEPTH", "MAX_SHAPES", "LightSphere", "PosedCamera", "PosedLight", "PosedMaterial", "PosedScene", "PosedShape",
    "camera_frame", "material_record", "pose", "primitive_box", "replica_shifts", "shape_params", "to_json",
]

_EMPTY = (np.full(3, np.inf), np.full(3, -np.inf))


@dataclass(frozen=True, slots=True)
class PosedCamera:
    type: str
    eye: np.ndarray
    lookat: np.ndarray
    up: np.ndarray
    fov_deg: tuple[float, float]
    resolution: tuple[int, int]
    background: tuple[float, float, float]
    to_world: np.ndarray
    fov_explicit: bool = False  # two fov values were given (else the vertical one is derived)


@dataclass(frozen=True, slots=True)
class PosedLight:
    type: str
    luminance: float
    color: tuple[float, float, float]
    position: np.ndarray | None
    radius: float | None
    to_world: np.ndarray


@dataclass(frozen=True, slots=True)
class LightSphere:
    """The white, unlit sphere the original draws for every point light, on or off: camera and
    mirror rays see it and it blocks the other lights' shadow rays (booga-shading.md §6.2). It
    moves with the objects above the light even under --compat booga, where the light itself
    shines from its literal position."""

    center: np.ndarray  # (3,) the world centre: to_world applied to `position`
    to_world: np.ndarray  # (4, 4) the light object's world matrix, its hierarchy included (compat too)
    position: np.ndarray  # (3,) the light's `position`, in its own coordinates
    radius: float
    on: bool
    loc: Loc  # of the pointLight node


@dataclass(frozen=True, slots=True)
class PosedMaterial:
    """The textures that colour a shape (deepest on its path wins) and the world matrix of the
    object they are attached to (textures are evaluated in that object's coordinates)."""

    materials: tuple[n.Material, ...]
    owner_to_world: np.ndarray


@dataclass(frozen=True, slots=True)
class PosedShape:
    type: str
    path: str
    node: n.Object
    to_world: np.ndarray
    material: PosedMaterial | None

    @property
    def bbox(self) -> tuple[np.ndarray, np.ndarray]:
        """World AABB of the 8 transformed corners of the primitive's local box."""
        return _transform_box(self.to_world, *primitive_box(self.node))

    @property
    def bbox_min(self) -> np.ndarray:
        return self.bbox[0]

    @property
    def bbox_max(self) -> np.ndarray:
        return self.bbox[1]


class _Digest:
    """The digest of a pose's shape records (`_records_digest`), made when a hash first needs it.
    A plan's frames share one. The walker's frames share the scene's last one while their records
    are the same: same node objects (which the cache keeps alive), paths and item numbers."""

    __slots__ = ("value", "cache")

    def __init__(self, cache: dict | None = None) -> None:
        self.value: str | None = None
        self.cache = cache

    def of(self, records: tuple) -> str:
        """The digest of `records`."""
        if self.value is None:
            last = self.cache.get("digest") if self.cache is not None else None
            if last is not None and _same_records(last[0], records):
                self.value = last[1]
            else:
                self.value = _records_digest(records)
                if self.cache is not None:
                    self.cache["digest"] = (records, self.value)
        return self.value


def _same_records(a: tuple, b: tuple) -> bool:
    return len(a) == len(b) and all(
        x[0] is y[0] and x[1] == y[1] and x[2] == y[2]
        and (x[3] is y[3] or (x[3] is not None and y[3] is not None and x[3][0] is y[3][0] and x[3][1] == y[3][1]))
        for x, y in zip(a, b))


@dataclass(frozen=True, slots=True)
class PosedScene:
    """Everything the renderer sees at one frame. `shapes` are in document pre-order, one per
    instance of a define, built only when asked; `shape_worlds` gives all their world matrices as
    one (N, 4, 4) array. Walker and plan both fill it with the traversal's shape records and the
    world matrix of every item (bsdl.traverse), from which `hash` is computed."""

    frame: float
    camera: PosedCamera | None
    lights: tuple[PosedLight, ...]
    _records: tuple = field(repr=False, compare=False)  # (node, path, item, material) per shape
    _worlds: np.ndarray = field(repr=False, compare=False)  # (items, 4, 4): every item's world matrix
    warnings: tuple[str, ...] = ()
    compat: str | None = None
    _static: _Digest = field(default_factory=_Digest, repr=False, compare=False)  # of _records; a plan's frames share one
    # A pose only the walker can make (--compat booga; cycle, morph, tumble or animated default
    # centres): hashed from its whole JSON, as every walker pose was before the plan and the
    # walker shared one traversal, so that output folders fingerprinted then stay current.
    walker_only: bool = field(default=False, repr=False, compare=False)
    _hash: list = field(default_factory=list, repr=False, compare=False)
    _built: list = field(default_factory=list, repr=False, compare=False)  # PosedShapes made on demand
    _light_spheres: tuple = field(default=(), repr=False, compare=False)  # LightSphere per point light

    @property
    def light_spheres(self) -> tuple[LightSphere, ...]:
        """The sphere of every point light, on or off, in document order (see LightSphere)."""
        return self._light_spheres

    @property
    def extra_light_spheres(self) -> bool:
        """True where `light_spheres` says more than `lights`: a point light is off, or (under
        --compat booga) a sphere's world matrix is not its light's. Only then do the spheres
        enter `hash` and `to_json`, so that other scenes keep the hash and JSON they had."""
        points = [lt for lt in self.lights if lt.type == "point"]
        return len(points) != len(self._light_spheres) or any(
            not np.array_equal(sphere.to_world, light.to_world) for sphere, light in zip(self._light_spheres, points))

    @property
    def shapes(self) -> tuple[PosedShape, ...]:
        """One PosedShape per shape, in document pre-order."""
        if not self._built:
            worlds = self._worlds
            self._built.append(tuple(
                PosedShape(node.keyword, path, node, worlds[item],
                           None if material is None else PosedMaterial(material[0], worlds[material[1]]))
                for node, path, item, material in self._records
            ))
        return self._built[0]

    @property
    def shape_records(self) -> tuple:
        """The traversal's shape records ((node, path, item, material) per shape): the same
        object for every frame a plan poses, which lets a renderer see that nothing but the
        matrices can have changed."""
        return self._records

    @property
    def item_worlds(self) -> np.ndarray:
        """Every item's world matrix, (items, 4, 4): with shape_records, all a frame's geometry
        depends on."""
        return self._worlds

    @property
    def shape_worlds(self) -> np.ndarray:
        """The shapes' world matrices, (N, 4, 4)."""
        if not self._records:
            return np.zeros((0, 4, 4))
        return self._worlds[[r[2] for r in self._records]]

    @property
    def hash(self) -> str:
        """A stable hash of everything the renderer sees (not the frame value itself), the same
        whether the walker or the plan posed it: the shapes' types, paths, parameters and material
        records with their item numbers, every item's world matrix (rounded to 30 bits), the
        camera and the lights. Matrices and floats are rounded so that last-bit differences
        between machines (FMA, BLAS) do not make a frame look stale. What a plan's frames share is
        digested once per plan (1.5 s -> a few ms per frame for 10,000 shapes). A walker-only pose
        (`walker_only`: no plan can make it, so no other path must agree with it) keeps the
        whole-JSON hash it has always had."""
        if not self._hash and self.walker_only:
            data = to_json(self)  # (with the light spheres where they say more than the lights)
            data.pop("frame")  # (no "hash" key yet: to_json adds it only once there is one)
            self._hash.append(hashlib.sha256(_canonical_text(data).encode()).hexdigest()[:20])
        if not self._hash:
            digest = hashlib.sha256(self._static.of(self._records).encode())
            digest.update(_quantized(self._worlds).tobytes())
            view = {"camera": _camera_json(self.camera), "lights": _lights_json(self.lights), "shapes": []}
            if self.extra_light_spheres:
                view["light_spheres"] = _spheres_json(self._light_spheres)
            digest.update(_canonical_text(view).encode())
            self._hash.append(digest.hexdigest()[:20])
        return self._hash[0]


# ------------------------------------------------------------------------------ local bounds


def _transform_box(m: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World AABB of the 8 transformed corners of a box."""
    if not np.all(np.isfinite(lo)):
        return _EMPTY
    corners = np.array([[x, y, z, 1.0] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    t = corners @ m.T
    return t[:, :3].min(axis=0), t[:, :3].max(axis=0)


def _union(a: tuple[np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    return np.minimum(a[0], b[0]), np.maximum(a[1], b[1])


def _points_box(points, pad: float = 0.0) -> tuple[np.ndarray, np.ndarray]:  # noqa: ANN001
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(p) == 0:
        return _EMPTY
    return p.min(axis=0) - pad, p.max(axis=0) + pad


def primitive_box(node: n.Object) -> tuple[np.ndarray, np.ndarray]:
    """The local bounding box of a primitive (BOOGA's conventions where known: a sphere is
    exactly centre ± r; tubes and discs use conservative boxes around their end points)."""
    if isinstance(node, n.Sphere):
        c = np.array(node.center)
        return c - node.radius, c + node.radius
    if isinstance(node, n.Box):
        a, b = np.array(node.corner1), np.array(node.corner2)
        return np.minimum(a, b), np.maximum(a, b)
    if isinstance(node, n.Cylinder):
        return _points_box([node.start, node.end], node.radius)
    if isinstance(node, n.Cone):
        return _points_box([node.start, node.end], max(node.start_radius, node.end_radius))
    if isinstance(node, n.Disc):
        return _points_box([node.center], node.radius)
    if isinstance(node, n.Torus):
        return _points_box([node.center], node.swept_radius + node.tube_radius)
    if isinstance(node, n.Triangle):
        return _points_box(node.vertices)
    if isinstance(node, n.Polygon):
        return _points_box(node.vertices)
    if isinstance(node, n.PolyExtrude):
        base = np.asarray(node.vertices, dtype=float)
        top = base + np.array([0.0, 0.0, node.height])
        return _points_box(np.vstack([base, top]))
    if isinstance(node, n.Text):
        # The text lies in the YZ plane from the origin: width ~ glyph advances, height as given.
        width = len([c for c in node.text if ord(c) < 128]) * (node.height * 0.75 + 2 * node.radius)
        return np.array([-node.radius, -node.radius, -node.radius]), np.array([node.radius, width, node.height])
    if isinstance(node, (n.BezierCurve, n.InterpolationCurve)):
        return _points_box(node.points, node.radius)
    if isinstance(node, n.BezierPatch):
        return _points_box(node.points)
    if isinstance(node, n.Nurbs):
        pts = [v for v in node.vectors if isinstance(v, tuple)]
        return _points_box(pts, node.diameter)
    if isinstance(node, n.NurbsShape):
        pts = [v for v in node.params if isinstance(v, tuple) and len(v) == 3]
        radius = max([v for v in node.params if isinstance(v, float)] + [0.0])
        if node.keyword in ("nurbsline", "nurbspolyline"):
            radius = node.diameter
        return _points_box(pts, radius) if pts else _EMPTY
    return _EMPTY


# ------------------------------------------------------------------------------ the walk


_TABLE_KINDS = ("move", "grow", "turn", "shear")  # what bsdl.plan.ActionTable evaluates


class _Poser:
    """One pose call, and the traversal's strategy at its frame: memoised animation matrices,
    bounds and shown children for this frame only; `cache` keeps what is frame-independent."""

    def __init__(self, frame: float, compat: bool, cache: dict, objects: tuple[n.Object, ...] = ()) -> None:
        self.frame = float(frame)
        self.compat = compat
        self.cache = cache  # per-scene, frame-independent: validated actions, curves, matrices, tables
        self.objects = objects  # the scene's, for the table of all its animation nodes (`_batch`)
        self.batch_matrices: np.ndarray | None = None  # that table's matrices at this frame, once needed
        self.matrices: dict[int, np.ndarray] = {}
        self.bounds: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self.shown: dict[int, tuple[n.Object, ...]] = {}
        self.warnings: dict[str, None] = {}
        self.items: list[Chain] = []  # the traversal's items, in its numbering
        self.slot_of: dict[int, int] = {}  # animation node -> its matrix in slot_matrices
        self.slot_matrices: list[np.ndarray] = []
        # Nodes a morph made at this frame: their ids are only valid during this call, so they are
        # never looked up in, nor stored into, the per-scene cache.
        self.transient: set[int] = set()

    def warn(self, message: str) -> None:
        self.warnings[message] = None

    def made(self, node: n.Object) -> n.Object:
        """Note a node made at this frame (a morph's blend); returns it."""
        self.transient.add(id(node))
        return node

    def _key(self, kind: str, node: n.Node) -> tuple | None:
        """The per-scene cache key for a node, or None for a node made at this frame."""
        return None if id(node) in self.transient else (kind, id(node))

    # The traversal's questions (bsdl.traverse.Strategy).

    def children(self, node: n.Object) -> tuple[n.Object, ...]:
        """The children traversed at this frame."""
        if isinstance(node, n.Animation):
            return self._animation_children(node)
        if isinstance(node, n.LevelOfDetail):
            return node.items[:1]  # the ray tracer always uses the first child
        return node.children

    def local(self, node: n.Object) -> np.ndarray:
        """The node's local matrix at this frame (an animation's replaces its own transform)."""
        key = id(node)
        m = self.matrices.get(key)
        if m is None:
            if isinstance(node, n.Animation) and node.on and node.keyword not in ("cycle", "morph"):
                m = self._animation_matrix(node)
            else:
                static_key = self._key("matrix", node)
                m = self.cache.get(static_key) if static_key else None
                if m is None:
                    m = np.array(node.transform, dtype=float).reshape(4, 4)
                    if static_key:
                        self.cache[static_key] = m
            self.matrices[key] = m
        return m

    def animation(self, node: n.Animation) -> int | None:
        """The number of the node's animation matrix at this frame (in `slot_matrices`); None for
        cycle and morph, which keep their own transform."""
        if node.keyword in ("cycle", "morph"):
            return None
        slot = self.slot_of.get(id(node))
        if slot is None:
            slot = self.slot_of[id(node)] = len(self.slot_matrices)
            self.slot_matrices.append(self.local(node))
        return slot

    def item(self, chain: Chain) -> int:
        """Keep the item's chain; `worlds` multiplies them all out at the end."""
        self.items.append(chain)
        return len(self.items) - 1

    def materials(self, node: n.Object) -> tuple[n.Material, ...]:
        """The node's textures; with --compat booga, those used through `define` with the
        transforms the original's copies had (`_booga_copies`), kept per scene."""
        if not self.compat:
            return node.materials
        key = self._key("booga textures", node)
        found = self.cache.get(key) if key else None
        if found is None:
            # (a morph's blends are made at this frame: their copies are not kept for the next)
            found = _booga_copies(node.materials, self.cache.setdefault("booga copies", {}) if key else {})
            if key:
                self.cache[key] = found
        return found

    def worlds(self) -> np.ndarray:
        """The items' world matrices: multiplied out as the plan does (bsdl.traverse.ChainGroups)."""
        slots = np.array(self.slot_matrices) if self.slot_matrices else np.zeros((0, 4, 4))
        return ChainGroups(self.items).worlds(slots)

    # Bounds and default centres.

    def is_static(self, node: n.Object) -> bool:
        """True if nothing in the subtree animates (its bounds do not depend on the frame)."""
        key = self._key("static", node)
        flag = self.cache.get(key) if key else None
        if flag is None:
            flag = not isinstance(node, n.Animation) and all(self.is_static(c) for c in node.children)
            if key:
                self.cache[key] = flag
        return flag

    def box(self, node: n.Object, depth: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of `node` in its parent's coordinates (its own/animation transform included)."""
        key = id(node)
        cached = self.bounds.get(key)
        if cached is not None:
            return cached
        if depth > MAX_DEPTH:
            raise BSDLLimitError(f"scene nests deeper than {MAX_DEPTH} levels", node.loc)
        static_key = self._key("box", node) if self.is_static(node) else None
        if static_key:
            cached = self.cache.get(static_key)
            if cached is not None:
                self.bounds[key] = cached
                return cached
        inner = self.inner_box(node, depth)
        result = _transform_box(self.local(node), *inner)
        self.bounds[key] = result
        if static_key:
            self.cache[static_key] = result
        return result

    def inner_box(self, node: n.Object, depth: int) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of `node`'s contents in its own coordinates (before its own transform)."""
        if isinstance(node, n.Primitive):
            return primitive_box(node)
        if isinstance(node, n.PointLight):
            return _points_box([node.position], node.radius)
        box = _EMPTY
        kids = self.children(node)
        if isinstance(node, n.MultiObject) and node.child is not None:
            child_box = self.box(node.child, depth + 1)
            for offset in replica_offsets(node.replicas):
                box = _union(box, (child_box[0] + offset, child_box[1] + offset))
            return box
        for child in kids:
            box = _union(box, self.box(child, depth + 1))
        return box

    def center_of(self, node: n.Animation) -> np.ndarray:
        """The default centre: the middle of the child's box at this frame (Q8 fixed: no lag).
        An empty box has centre (0,0,0), as in the original."""
        box = _EMPTY
        for child in self.children(node):
            box = _union(box, self.box(child))
        if not np.all(np.isfinite(box[0])):
            return np.zeros(3)
        return 0.5 * (box[0] + box[1])

    # Animation.

    def _timing(self, action: n.Action) -> tuple[ModellingFunction, ActionTiming, tuple[str, ...]]:
        """The action's validated function and timing, and the warnings validating them gave."""
        key = ("timing", id(action), self.compat)  # times is validated differently with compat (Q16)
        cached = self.cache.get(key)
        if cached is None:
            fn, w1 = ModellingFunction.create(action.function.name, action.function.start, action.function.end,
                                              action.function.step)
            timing, w2 = ActionTiming.create(action.startframe, action.endframe, action.times, action.wait,
                                             compat_booga=self.compat)
            where = f"{action.loc}: "
            cached = (fn, timing, tuple(where + w for w in (*w1, *w2)))
            self.cache[key] = cached
        return cached

    def _curve(self, ref: n.CurveRef | None):  # noqa: ANN202
        if ref is None:
            return None
        key = ("curve", id(ref))
        if key not in self.cache:
            c = ref.curve
            try:
                if isinstance(c, n.Nurbs):
                    curve, ws = NurbsCurve.from_bsdl(c.uknots, c.vectors, c.weights)
                else:
                    curve, ws = InterpolationCurve.create(c.radius, c.points)
            except NurbsError as exc:
                curve, ws = None, [f"{c.loc}: {exc}; the curve is ignored"]
            self.cache[key] = (curve, tuple(ws))
        curve, ws = self.cache[key]
        for w in ws:
            self.warn(w)
        return curve

    _KIND = {"grow": "scalefactor", "move": "direction", "turn": "alpha", "shear": "shearfactor",
             "tumble": "tumblepath", "cycle": "cycling", "morph": "morphing"}

    def _matching(self, node: n.Animation, action: n.Action) -> bool:
        ok = self._KIND.get(node.keyword) in action.kinds
        if ok and node.keyword in ("turn", "shear"):
            ok = action.axis is not None
        return ok

    def _skipped(self, node: n.Animation, action: n.Action) -> str:
        return f"{action.loc}: action is not of type {node.keyword}; skipped"

    def _actions(self, node: n.Animation):  # noqa: ANN202 - yields (action, fn, timing)
        """The node's actions of its kind, in written order, with their validated function and
        timing; warns of the others and of what validation changed."""
        for action in node.actions:
            if not self._matching(node, action):
                self.warn(self._skipped(node, action))
                continue
            fn, timing, warnings = self._timing(action)
            for w in warnings:
                self.warn(w)
            yield action, fn, timing

    def slot_actions(self, node: n.Animation) -> tuple[list[tuple], tuple[str, ...]]:
        """A move, grow, turn or shear node's actions in composition order (by startframe, ties
        as written): (action, fn, timing, centre), centre None where the node's default centre
        is used; and the frame-independent warnings in the order the walker gives them."""
        warnings: list[str] = []
        ordered = []
        for action in node.actions:
            if not self._matching(node, action):
                warnings.append(self._skipped(node, action))
                continue
            fn, timing, ws = self._timing(action)
            warnings += ws
            centre = np.array(action.center) if action.center is not None else None
            if centre is None and node.keyword == "move":
                centre = np.zeros(3)  # a move has no centre
            ordered.append((timing.startframe, action, fn, timing, centre))
            axis_zero = action.axis is not None and math.sqrt(sum(x * x for x in action.axis)) < EPSILON
            if node.keyword == "turn" and axis_zero:
                warnings.append(f"{action.loc}: rotation: zero axis, no rotation")
            elif node.keyword == "shear" and axis_zero:
                warnings.append(f"{action.loc}: shear: zero axis, using the -z normal as BOOGA does")
        ordered.sort(key=lambda a: a[0])  # stable: ties keep input order, as compose_actions
        return [a[1:] for a in ordered], tuple(warnings)

    def fixed_slot_actions(self, node: n.Animation) -> tuple[list[tuple] | None, tuple[str, ...]]:
        """`slot_actions` with the default centre filled in; None for the actions where that
        centre moves with an animated child (then only the walker, at its frame, has it)."""
        ordered, warnings = self.slot_actions(node)
        if any(c is None for *_, c in ordered):
            if not all(self.is_static(c) for c in self.children(node)):
                return None, warnings
            centre = self.center_of(node)
            ordered = [(action, fn, timing, centre if c is None else c) for action, fn, timing, c in ordered]
        return ordered, warnings

    def _table(self, node: n.Animation) -> tuple[ActionTable, tuple[str, ...]]:
        """The node's actions as a one-slot ActionTable (kept per scene) and their warnings."""
        key = self._key("table", node)
        cached = self.cache.get(key) if key else None
        if cached is None:
            ordered, warnings = self.slot_actions(node)
            cached = (ActionTable([node.keyword], [(0, *a) for a in ordered]), warnings)
            if key:
                self.cache[key] = cached
        return cached

    def _batch(self) -> tuple[ActionTable, dict[int, tuple[int, tuple[str, ...]]]]:
        """The scene's move, grow, turn and shear nodes whose centres do not move, as one
        ActionTable (kept per scene; one array evaluation per frame instead of one per node), with
        each node's slot and warnings. The others take `_table` at the frame."""
        cached = self.cache.get("batch")
        if cached is None:
            kinds: list[str] = []
            actions: list = []
            slots: dict[int, tuple[int, tuple[str, ...]]] = {}
            seen: set[int] = set()
            stack = list(self.objects)
            while stack:
                node = stack.pop()
                if id(node) in seen:
                    continue
                seen.add(id(node))
                stack.extend(node.children)
                if not (isinstance(node, n.Animation) and node.on and node.keyword in _TABLE_KINDS):
                    continue
                ordered, warnings = self.fixed_slot_actions(node)
                if ordered is None:
                    continue
                slots[id(node)] = (len(kinds), warnings)
                actions += [(len(kinds), *a) for a in ordered]
                kinds.append(node.keyword)
            cached = self.cache["batch"] = (ActionTable(kinds, actions), slots)
        return cached

    def _animation_matrix(self, node: n.Animation) -> np.ndarray:
        if node.keyword in _TABLE_KINDS and not self.compat:
            # The plan's arithmetic, so that walker and plan give the same bits (and one hash).
            table, slots = self._batch()
            slot = slots.get(id(node))  # (a morph's blends are not the scene's nodes: never found)
            if slot is not None:
                for w in slot[1]:
                    self.warn(w)
                if self.batch_matrices is None:
                    self.batch_matrices = table.matrices(self.frame)
                return self.batch_matrices[slot[0]]
            table, warnings = self._table(node)
            for w in warnings:
                self.warn(w)
            return table.matrices(self.frame, self.center_of(node) if table.needs_centre else None)[0]
        # Tumble, and --compat booga: BOOGA's elementary steps one by one (bsdl.transforms).
        steps = []
        center_cache: list[np.ndarray] = []

        def center(action: n.Action) -> np.ndarray:
            if action.center is not None:
                return np.array(action.center)
            if not center_cache:
                center_cache.append(self.center_of(node))
            return center_cache[0]

        compat = self.compat
        for action, fn, timing in self._actions(node):
            kind = node.keyword
            if kind == "tumble":
                for w in tumble_timing_warnings(timing):
                    self.warn(f"{action.loc}: {w}")
                path = self._curve(action.tumblepath)
                if path is None:
                    continue
                u = tumble_parameter(fn, timing, self.frame)
                t = tumble(u, path, self._curve(action.tumblecenter), self._curve(action.tumbledirection),
                           compat_booga=compat)
            else:
                k = compute_ticks(fn, timing, self.frame)
                if kind == "grow":
                    t = grow(action.scalefactor, k, center(action))
                elif kind == "move":
                    t = move(action.direction, k)
                elif kind == "turn":
                    t = turn(action.alpha, action.axis, k, center(action), compat_booga=compat)
                else:
                    t = shear(action.shearfactor, action.axis, k, center(action), compat_booga=compat)
            for w in t.warnings:
                self.warn(f"{action.loc}: {w}")
            steps.append((timing.startframe, t))
        return compose_actions(steps)

    def _sum_ticks(self, node: n.Animation, weight: str | None) -> list[tuple[float, float]]:
        return [(compute_ticks(fn, timing, self.frame), getattr(action, weight) if weight else 1.0)
                for action, fn, timing in self._actions(node)]

    def _animation_children(self, node: n.Animation) -> tuple[n.Object, ...]:
        key = id(node)
        shown = self.shown.get(key)
        if shown is not None:
            return shown
        if node.keyword == "cycle" and node.items:
            if node.on:
                K = sum(k for k, _ in self._sum_ticks(node, None))
                shown = (node.items[cycle_index(K, len(node.items), compat_booga=self.compat)],)
            else:
                shown = node.items[:1]
        elif node.keyword == "morph":
            shown = self._morph(node)
        else:
            shown = node.items[-1:]
        self.shown[key] = shown
        return shown

    def _morph(self, node: n.Animation) -> tuple[n.Object, ...]:
        if len(node.items) < 2:
            return node.items[:1]
        a, b = node.items[0], node.items[1]
        K = morph_weight(self._sum_ticks(node, "morphing")) if node.on else 0.0
        return (_interpolate(a, b, K, self),)


def _booga_copies(materials: tuple[n.Material, ...], memo: dict[int, tuple[n.Material, n.Material]]
                  ) -> tuple[n.Material, ...]:
    """`materials` as the original used them: every texture that carries a `copy_transform` (a
    checker, shader, polygonmapper or texture list used through `define`) has it as its transform,
    down through checkers and texture lists (whose own copies keep their children's transforms).
    The same tuple where nothing changes; `memo` (id -> (texture, its copy)) keeps one copy per
    texture, so that textures shared before are shared after."""
    out = tuple(_booga_copy(m, memo) for m in materials)
    return materials if all(a is b for a, b in zip(out, materials)) else out


def _booga_copy(m: n.Material, memo: dict[int, tuple[n.Material, n.Material]]) -> n.Material:
    known = memo.get(id(m))
    if known is not None and known[0] is m:
        return known[1]
    changes: dict[str, Any] = {}
    if isinstance(m, n.Checker):
        for side in ("even", "odd"):
            texture = getattr(m, side)
            if texture is not None and (copy := _booga_copy(texture, memo)) is not texture:
                changes[side] = copy
    elif isinstance(m, n.TextureList) and (items := _booga_copies(m.items, memo)) is not m.items:
        changes["items"] = items
    if m.copy_transform is not None and m.copy_transform != m.transform:
        changes["transform"] = m.copy_transform
    copy = replace(m, **changes) if changes else m
    memo[id(m)] = (m, copy)  # (holding m keeps its id from being reused)
    return copy


# Fields every object has besides its own parameters: not interpolated, not part of shape_params.
_COMMON_FIELDS = {"keyword", "loc", "materials", "name", "transform"}


def _interpolate(a: n.Object, b: n.Object, K: float, poser: _Poser) -> n.Object:
    """Morph3D's interpolate(A, B, K) (spec 5.7): parameters and the 12 matrix entries blended."""
    if abs(K) < EPSILON:
        return a
    if abs(K - 1) < EPSILON:
        return b
    if isinstance(a, n.Group) and isinstance(b, n.Group):
        items = []
        for i in range(max(len(a.items), len(b.items))):
            if i < len(a.items) and i < len(b.items):
                ca, cb = a.items[i], b.items[i]
                if isinstance(ca, n.Group) or isinstance(cb, n.Group):
                    items.append(poser.made(replace(ca, items=())) if isinstance(ca, n.Group) else ca)  # one level only
                else:
                    items.append(_interpolate(ca, cb, K, poser))
            else:
                items.append(a.items[i] if i < len(a.items) else b.items[i])
        return poser.made(replace(a if K < 0.5 else b, items=tuple(items),
                                  transform=_mix_matrix(a.transform, b.transform, K)))
    if type(a) is not type(b):
        poser.warn(f"{a.loc}: morph needs two primitives of the same keyword or two lists")
        return a if K < 0.5 else b
    template = a if K < 0.5 else b
    changes: dict[str, Any] = {"transform": _mix_matrix(a.transform, b.transform, K)}
    for f in fields(a):
        if f.name in _COMMON_FIELDS:
            continue
        va, vb = getattr(a, f.name), getattr(b, f.name)
        if isinstance(va, float) and isinstance(vb, float):
            changes[f.name] = morph_mix(va, vb, K)
        elif isinstance(va, tuple) and isinstance(vb, tuple) and len(va) == len(vb) and va and \
                all(isinstance(x, float) for x in va + vb):
            changes[f.name] = tuple(morph_mix(x, y, K) for x, y in zip(va, vb))
        else:
            changes[f.name] = va
    if a.materials and b.materials and type(a.materials[-1]) is type(b.materials[-1]):
        changes["materials"] = (_mix_material(a.materials[-1], b.materials[-1], K),)
    return poser.made(replace(template, **changes))


def _mix_matrix(a: n.Mat4, b: n.Mat4, K: float) -> n.Mat4:
    return tuple(morph_mix(x, y, K) for x, y in zip(a, b))


def _mix_material(a: n.Material, b: n.Material, K: float) -> n.Material:
    changes: dict[str, Any] = {}
    for name in ("ambient", "diffuse", "specular", "transparency", "reflectivity", "refraction_index", "specpow"):
        if hasattr(a, name):
            va, vb = getattr(a, name), getattr(b, name)
            if isinstance(va, tuple):
                changes[name] = tuple(morph_mix(x, y, K) for x, y in zip(va, vb))
            elif name == "specpow":
                changes[name] = int(morph_mix(float(va), float(vb), K))
            else:
                changes[name] = morph_mix(va, vb, K)
    return replace(a, **changes)


# ------------------------------------------------------------------------------ pose


def pose(scene: n.Scene, frame: float, *, compat: str | None = None, cache: dict | None = None,
         walk: bool = False) -> PosedScene:
    """The posed scene at `frame` (a real number). `compat="booga"` reproduces the original's
    numbers (angle snapping, the shear angle, cameras and lights that ignore transforms) and its
    texture-copy bug (textures used through `define` lose their own transforms).
    `cache` may hold frame-independent work between calls on the same scene (validated actions,
    curves, the compiled PosePlan); the result never depends on it. `walk=True` forces the
    object-by-object walker (the reference the plan is tested against; same pose, same hash)."""
    if compat not in (None, "booga"):
        raise ValueError(f"unknown compat mode {compat!r}")
    booga = compat == "booga"
    cache = cache if cache is not None else {}
    if "expanded" not in cache:
        from .info import expanded_shape_count

        cache["expanded"] = expanded_shape_count(scene.objects)
        if cache["expanded"] > MAX_SHAPES:
            raise BSDLLimitError(f"the scene expands to {cache['expanded']} shapes through its definitions "
                                 f"(more than {MAX_SHAPES})", scene.objects[0].loc)
    if not booga and not walk:
        plan = _plan_for(scene, cache)
        if plan is not None:
            return _posed_scene(frame, plan.split, plan.worlds(frame), plan.warnings, None, plan.static)
    poser = _Poser(frame, booga, cache, scene.objects)
    records = traverse(scene.objects, poser)
    for warning in unsupported_warnings(records):
        poser.warn(warning)
    walker_only = booga or _plan_for(scene, cache) is None
    return _posed_scene(frame, _split(records), poser.worlds(), tuple(poser.warnings), compat, _Digest(cache),
                        walker_only)


def _plan_for(scene: n.Scene, cache: dict) -> PosePlan | None:
    """The scene's PosePlan, compiled on first use and kept in `cache`; None if unplannable."""
    plan = cache.get("plan")
    if plan is None:
        compile_poser = _Poser(0.0, False, cache)
        try:
            plan = PosePlan(scene, compile_poser)
        except Unplannable:
            plan = False
        else:
            plan.warnings = tuple(compile_poser.warnings) + tuple(unsupported_warnings(plan.records))
            plan.split = _split(plan.records)  # (the traversal raised past MAX_SHAPES already)
            plan.static = _Digest()  # of the shape records, shared by every frame's hash
        cache["plan"] = plan
    return plan or None


def _split(records: list[Record]) -> tuple[tuple, tuple[Record, ...]]:
    """A traversal's records as (the shape records (node, path, item, material), the camera and
    light records); a plan splits its records once for all frames."""
    shapes = tuple(r[1:] for r in records if r[0] == "shape")
    return shapes, tuple(r for r in records if r[0] in ("camera", "light", "off_light"))


def _posed_scene(frame: float, split: tuple[tuple, tuple[Record, ...]], worlds: np.ndarray,
                 warnings: tuple[str, ...], compat: str | None, static: _Digest, walker_only: bool = False) -> PosedScene:
    """The PosedScene of a traversal's (split) records and its items' world matrices."""
    booga = compat == "booga"
    shapes, views = split
    camera = None
    lights = []
    spheres = []
    for kind, node, item in views:
        world = np.eye(4) if booga else worlds[item]
        if kind == "camera":
            camera = _posed_camera(node, world)
            continue
        if kind == "light":
            lights.append(_posed_light(node, world))
        if isinstance(node, n.PointLight):
            spheres.append(_light_sphere(node, worlds[item]))  # the hierarchy's matrix, compat or not
    return PosedScene(float(frame), camera, tuple(lights), shapes, worlds, warnings, compat, static,
                      walker_only=walker_only, _light_spheres=tuple(spheres))


def _records_digest(shapes: tuple) -> str:
    """What a pose's hash takes from its shape records: every shape's type, path, parameters and
    material records, with the world matrices referred to by item number (hashed apart)."""
    records = [[node.keyword, path, item, shape_params(node),
                None if material is None else [[_plain(m) for m in material[0]], material[1]]]
               for node, path, item, material in shapes]
    return hashlib.sha256(_canonical_text(records).encode()).hexdigest()


def _unit(v: np.ndarray) -> np.ndarray:
    length = float(np.linalg.norm(v))
    return v / length if length > 0 else v


def camera_frame(eye: np.ndarray, lookat: np.ndarray, up: np.ndarray) -> np.ndarray:
    """BOOGA's viewing frame as a camera-to-world matrix: columns u (screen right), v (screen up),
    n (view direction) and the eye; n = unit(lookat - eye), v = unit(up - (n.up) n), u = n x v."""
    nvec = _unit(lookat - eye)
    v = _unit(up - np.dot(nvec, up) * nvec)
    u = np.cross(nvec, v)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = u, v, nvec, eye
    return m


def _posed_camera(node: n.Camera, world: np.ndarray) -> PosedCamera:
    from .info import derived_fov

    v = node.viewing or n.Viewing("perspective", node.loc)
    eye = (world @ np.array([*v.eye, 1.0]))[:3]
    lookat = (world @ np.array([*v.lookat, 1.0]))[:3]
    up = world[:3, :3] @ np.array(v.up)
    return PosedCamera(v.keyword, eye, lookat, up, derived_fov(v), v.resolution, node.background,
                       camera_frame(eye, lookat, up), len(v.fov) > 1)


def _light_sphere(node: n.PointLight, world: np.ndarray) -> LightSphere:
    position = np.array(node.position, dtype=float)
    return LightSphere((world @ np.append(position, 1.0))[:3], world, position, node.radius, node.on, node.loc)


def _posed_light(node: n.Light, world: np.ndarray) -> PosedLight:
    position = radius = None
    if isinstance(node, n.PointLight):
        position = (world @ np.array([*node.position, 1.0]))[:3]
        radius = node.radius
    kind = "point" if isinstance(node, n.PointLight) else "ambient" if isinstance(node, n.AmbientLight) else "light"
    return PosedLight(kind, node.luminance, node.color, position, radius, world)


# ------------------------------------------------------------------------------ JSON


def _quantized(m: np.ndarray) -> np.ndarray:
    """Matrices rounded to 30 mantissa bits (about 9 significant digits), as in `_rounded`."""
    mantissa, exponent = np.frexp(np.asarray(m, dtype=np.float64))
    q = np.ldexp(np.round(np.ldexp(mantissa, 30)), exponent - 30)
    return np.where(q == 0, 0.0, q)  # -0.0 and 0.0 hash alike


def _rounded(x: Any) -> Any:
    if isinstance(x, float):
        return float(f"{x:.10g}") if math.isfinite(x) else str(x)
    if isinstance(x, dict):
        return {k: _rounded(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_rounded(v) for v in x]
    return x


def _json_default(x: Any) -> Any:
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.floating):
        return float(x)
    raise TypeError(type(x))


def _mat(m: np.ndarray) -> list[list[float]]:
    return [[float(x) for x in row] for row in m]


def _canonical_text(data: Any) -> str:
    """JSON with sorted keys and floats rounded (`_rounded`): what the hash reads."""
    return json.dumps(_rounded(data), sort_keys=True, separators=(",", ":"), default=_json_default)


def shape_params(node: n.Object) -> dict[str, Any]:
    """A primitive's own parameters as written, in its local coordinates."""
    out: dict[str, Any] = {}
    for f in fields(node):
        if f.name in _COMMON_FIELDS:
            continue
        out[f.name] = _plain(getattr(node, f.name))
    return out


# Node fields a record leaves out: where it came from, and what only --compat booga uses (a pose
# in that mode has applied it, bsdl.nodes.Material).
_UNRECORDED = ("keyword", "loc", "copy_transform")


def _plain(value: Any) -> Any:
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    if isinstance(value, n.Node):
        return {"type": value.keyword, **{f.name: _plain(getattr(value, f.name)) for f in fields(value)
                                          if f.name not in _UNRECORDED}}
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    return value


def material_record(material: PosedMaterial | None) -> dict[str, Any]:
    """The JSON record of a shape's material; `background` when no texture is on its path
    (the original painted such objects the camera's background colour, unlit)."""
    if material is None:
        return {"type": "background"}
    items = [_plain(m) for m in material.materials]
    record = items[-1] if len(items) == 1 else {"type": "texture", "items": items}
    record["owner_to_world"] = _mat(material.owner_to_world)
    return record


def _camera_json(cam: PosedCamera | None) -> dict[str, Any] | None:
    if cam is None:
        return None
    return {"type": cam.type, "eye": cam.eye.tolist(), "lookat": cam.lookat.tolist(), "up": cam.up.tolist(),
            "fov_deg": [float(cam.fov_deg[0]), float(cam.fov_deg[1])], "resolution": list(cam.resolution),
            "background": list(cam.background), "to_world": _mat(cam.to_world)}


def _lights_json(lights: tuple[PosedLight, ...]) -> list[dict[str, Any]]:
    # A point light's radius where it is not the default 1 (its drawn sphere and its shadow test
    # depend on it); left out otherwise, so the poses of scenes that never set one keep their hash.
    return [{"type": lt.type, "luminance": lt.luminance, "color": list(lt.color),
             "position": None if lt.position is None else lt.position.tolist(), "to_world": _mat(lt.to_world),
             **({"radius": lt.radius} if lt.radius not in (None, 1.0) else {})}
            for lt in lights]


def _spheres_json(spheres: tuple[LightSphere, ...]) -> list[dict[str, Any]]:
    return [{"center": s.center.tolist(), "radius": s.radius, "on": s.on, "to_world": _mat(s.to_world)}
            for s in spheres]


def to_json(posed: PosedScene) -> dict[str, Any]:
    """The `render-anim pose --json` object for one frame; `light_spheres` only where they say
    more than `lights` (PosedScene.extra_light_spheres)."""
    # A nullobject has no box (the original's is null too).
    shapes = [{"type": s.type, "path": s.path, "params": shape_params(s.node), "to_world": _mat(s.to_world),
               "bbox": None if isinstance(s.node, n.NullObject) else {"min": lo.tolist(), "max": hi.tolist()},
               "material": material_record(s.material)}
              for s in posed.shapes for lo, hi in (s.bbox,)]  # one box transform per shape
    out = {"frame": posed.frame, "camera": _camera_json(posed.camera), "lights": _lights_json(posed.lights),
           "shapes": shapes}
    if posed.extra_light_spheres:
        out["light_spheres"] = _spheres_json(posed.light_spheres)
    if posed._hash:
        out["hash"] = posed._hash[0]
    return out
