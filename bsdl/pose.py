"""pose(scene, frame) -> PosedScene: the flat, posed scene the renderer sees at one frame.

Pure: the result depends only on the scene, the frame and the mode; nothing is carried from one
frame to the next (the original mutated its tree and its default centres lagged a frame).
Inner animations are evaluated before an outer one needs their bounding box.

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
from .errors import BSDLLimitError
from .functions import EPSILON, ModellingFunction
from .nurbs import InterpolationCurve, NurbsCurve, NurbsError
from .transforms import compose_actions, grow, move, shear, tumble, turn

# Deepest chain of objects (nesting plus definitions used inside definitions) a pose will walk.
MAX_DEPTH = 400
# A scene whose definitions multiply out to more shapes than this is refused, not expanded.
MAX_SHAPES = 5_000_000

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


@dataclass(frozen=True, slots=True)
class PosedScene:
    """Everything the renderer sees at one frame. `shapes` are in document pre-order, one per
    instance of a define. A scene posed through a PosePlan builds its PosedShape objects only
    when asked; `shape_worlds` gives all world matrices as one (N, 4, 4) array either way."""

    frame: float
    camera: PosedCamera | None
    lights: tuple[PosedLight, ...]
    _shapes: list = field(repr=False, compare=False)  # [tuple of PosedShape] or [records, worlds]
    warnings: tuple[str, ...] = ()
    compat: str | None = None
    _hash: list = field(default_factory=list, repr=False, compare=False)
    _static_digest: str | None = field(default=None, repr=False, compare=False)
    _built: list = field(default_factory=list, repr=False, compare=False)  # PosedShapes made on demand

    @property
    def shapes(self) -> tuple[PosedShape, ...]:
        if len(self._shapes) == 1:
            return self._shapes[0]
        if not self._built:
            records, worlds = self._shapes
            self._built.append(tuple(
                PosedShape(node.keyword, path, node, worlds[item],
                           None if material is None else PosedMaterial(material[0], worlds[material[1]]))
                for node, path, item, material in records
            ))
        return self._built[0]

    @property
    def shape_worlds(self) -> np.ndarray:
        if len(self._shapes) == 2:
            records, worlds = self._shapes
            return worlds[[r[2] for r in records]] if records else np.zeros((0, 4, 4))
        shapes = self._shapes[0]
        return np.array([s.to_world for s in shapes]) if shapes else np.zeros((0, 4, 4))

    @property
    def hash(self) -> str:
        """A stable hash of everything the renderer sees (not the frame value itself)."""
        if not self._hash and self._static_digest is not None and len(self._shapes) == 2:
            # Posed through a PosePlan: what is fixed per scene (types, paths, parameters,
            # materials) was digested once; per frame only the matrices and the camera and lights
            # are hashed (1.5 s -> a few ms for 10,000 shapes).
            _, worlds = self._shapes
            digest = hashlib.sha256(self._static_digest.encode())
            digest.update(_quantized(worlds).tobytes())
            extra = to_json(replace(self, _shapes=[()], _hash=[], _built=[]))
            extra.pop("frame")
            digest.update(json.dumps(_rounded(extra), sort_keys=True, separators=(",", ":"),
                                     default=_json_default).encode())
            self._hash.append(digest.hexdigest()[:20])
        if not self._hash:
            data = to_json(self)
            data.pop("frame")
            data.pop("hash", None)
            # Rounded so that last-bit differences between machines (FMA, BLAS) do not make a
            # frame look stale; 10 significant digits is far below anything visible.
            text = json.dumps(_rounded(data), sort_keys=True, separators=(",", ":"), default=_json_default)
            self._hash.append(hashlib.sha256(text.encode()).hexdigest()[:20])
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


class _Poser:
    """One pose call: memoised animation matrices and bounds for this frame only."""

    def __init__(self, frame: float, compat: bool, cache: dict) -> None:
        self.frame = float(frame)
        self.compat = compat
        self.cache = cache  # per-scene, frame-independent: validated actions and curves
        self.matrices: dict[int, np.ndarray] = {}
        self.bounds: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self.shown: dict[int, tuple[n.Object, ...]] = {}
        self.warnings: dict[str, None] = {}

    def warn(self, message: str) -> None:
        self.warnings[message] = None

    # Which children are traversed at this frame, and the node's local matrix.

    def children(self, node: n.Object) -> tuple[n.Object, ...]:
        if isinstance(node, n.Animation):
            return self._animation_children(node)
        if isinstance(node, n.LevelOfDetail):
            return node.items[:1]  # the ray tracer always uses the first child
        return node.children

    def local(self, node: n.Object) -> np.ndarray:
        key = id(node)
        m = self.matrices.get(key)
        if m is None:
            if isinstance(node, n.Animation) and node.on and node.keyword not in ("cycle", "morph"):
                m = self._animation_matrix(node)
            else:
                static_key = ("matrix", key)
                m = self.cache.get(static_key)
                if m is None:
                    m = self.cache[static_key] = np.array(node.transform, dtype=float).reshape(4, 4)
            self.matrices[key] = m
        return m

    def is_static(self, node: n.Object) -> bool:
        """True if nothing in the subtree animates (its bounds do not depend on the frame)."""
        key = ("static", id(node))
        flag = self.cache.get(key)
        if flag is None:
            flag = not isinstance(node, n.Animation) and all(self.is_static(c) for c in node.children)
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
        static = self.is_static(node)
        if static:
            cached = self.cache.get(("box", key))
            if cached is not None:
                self.bounds[key] = cached
                return cached
        inner = self.inner_box(node, depth)
        result = _transform_box(self.local(node), *inner)
        self.bounds[key] = result
        if static:
            self.cache[("box", key)] = result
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
            for offset in _replica_offsets(node.replicas):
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

    def _timing(self, action: n.Action) -> tuple[ModellingFunction, ActionTiming]:
        key = ("timing", id(action))
        cached = self.cache.get(key)
        if cached is None:
            fn, w1 = ModellingFunction.create(action.function.name, action.function.start, action.function.end,
                                              action.function.step)
            timing, w2 = ActionTiming.create(action.startframe, action.endframe, action.times, action.wait,
                                             compat_booga=self.compat)
            where = f"{action.loc}: "
            cached = (fn, timing, tuple(where + w for w in (*w1, *w2)))
            self.cache[key] = cached
        for w in cached[2]:
            self.warn(w)
        return cached[0], cached[1]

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
        if not ok:
            self.warn(f"{action.loc}: action is not of type {node.keyword}; skipped")
        return ok

    def _animation_matrix(self, node: n.Animation) -> np.ndarray:
        steps = []
        center_cache: list[np.ndarray] = []

        def center(action: n.Action) -> np.ndarray:
            if action.center is not None:
                return np.array(action.center)
            if not center_cache:
                center_cache.append(self.center_of(node))
            return center_cache[0]

        compat = self.compat
        for action in node.actions:
            if not self._matching(node, action):
                continue
            fn, timing = self._timing(action)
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

    def _sum_ticks(self, node: n.Animation, weight: str | None) -> float:
        total = []
        for action in node.actions:
            if not self._matching(node, action):
                continue
            fn, timing = self._timing(action)
            k = compute_ticks(fn, timing, self.frame)
            total.append((k, getattr(action, weight) if weight else 1.0))
        return total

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


def replica_shifts(node: n.MultiObject) -> list[tuple[int, np.ndarray]]:
    """(index, 4x4 shift) of each copy of a multiobject's child, in document order. Copies are
    shifted in the multiobject's own space, after the child's own transform."""
    shifts = []
    for i, offset in enumerate(_replica_offsets(node.replicas)):
        shift = np.eye(4)
        shift[:3, 3] = offset
        shifts.append((i, shift))
    return shifts


def _replica_offsets(replicas: tuple[tuple[int, n.Vec3], ...]) -> list[np.ndarray]:
    offsets = [np.zeros(3)]
    for count, d in replicas:
        step = np.array(d)
        offsets = [o + i * step for i in range(count) for o in offsets]
    return offsets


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
                    items.append(replace(ca, items=()) if isinstance(ca, n.Group) else ca)  # one level only
                else:
                    items.append(_interpolate(ca, cb, K, poser))
            else:
                items.append(a.items[i] if i < len(a.items) else b.items[i])
        return replace(a if K < 0.5 else b, items=tuple(items), transform=_mix_matrix(a.transform, b.transform, K))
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
    return replace(template, **changes)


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
    numbers (angle snapping, the shear angle, cameras and lights that ignore transforms).
    `cache` may hold frame-independent work between calls on the same scene (validated actions,
    curves, the compiled PosePlan); the result never depends on it. `walk=True` forces the
    object-by-object walker (the reference the plan is tested against)."""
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
            return _pose_with_plan(plan, frame)
    poser = _Poser(frame, booga, cache)
    shapes: list[PosedShape] = []
    lights: list[PosedLight] = []
    camera: PosedCamera | None = None
    unsupported: dict[str, int] = {}

    # Explicit stack: (node, parent world matrix, inherited material, path, depth).
    stack: list[tuple[n.Object, np.ndarray, PosedMaterial | None, str, int]] = [
        (obj, np.eye(4), None, "", 0) for obj in reversed(scene.objects)
    ]
    while stack:
        node, parent, material, path, depth = stack.pop()
        if depth > MAX_DEPTH:
            raise BSDLLimitError(f"scene nests deeper than {MAX_DEPTH} levels", node.loc)
        world = parent @ poser.local(node)
        here = f"{path}/{node.keyword}" if path else node.keyword
        if node.materials:
            material = PosedMaterial(node.materials, world)
        if isinstance(node, n.Primitive):
            if isinstance(node, n.NullObject):
                continue
            shapes.append(PosedShape(node.keyword, here, node, world, material))
            if len(shapes) > MAX_SHAPES:
                raise BSDLLimitError(f"the scene expands to more than {MAX_SHAPES} shapes", node.loc)
            continue
        if isinstance(node, n.Camera):
            if camera is None and node.on:
                camera = _posed_camera(node, np.eye(4) if booga else world)
            continue
        if isinstance(node, n.Light):
            if node.on:
                lights.append(_posed_light(node, np.eye(4) if booga else world))
        if isinstance(node, n.BuildingPart):
            unsupported["building system"] = unsupported.get("building system", 0) + 1
            continue
        if isinstance(node, n.MultiObject):
            if node.child is not None:
                for i, shift in reversed(replica_shifts(node)):
                    stack.append((node.child, world @ shift, material, f"{here}#{i}", depth + 1))
            continue
        for child in reversed(poser.children(node)):
            stack.append((child, world, material, here, depth + 1))
    for warning in _unsupported_warnings(unsupported):
        poser.warn(warning)
    return PosedScene(float(frame), camera, tuple(lights), [tuple(shapes)], tuple(poser.warnings), compat)


def _unsupported_warnings(counts: dict[str, int]) -> list[str]:
    return [f"{count} {what} node(s) are parsed but not turned into geometry yet; they are not rendered"
            for what, count in counts.items()]


def _plan_for(scene: n.Scene, cache: dict):  # noqa: ANN202 - a PosePlan or None
    plan = cache.get("plan")
    if plan is None:
        from .plan import PosePlan, Unplannable

        compile_poser = _Poser(0.0, False, cache)
        try:
            plan = PosePlan(scene, compile_poser)
            counts: dict[str, int] = {}
            for r in plan.records:
                if r[0] == "unsupported":
                    counts[r[1]] = counts.get(r[1], 0) + 1
            plan.warnings = tuple(compile_poser.warnings) + tuple(_unsupported_warnings(counts))
            plan.shape_records = tuple((r[1], r[2], r[3], r[4]) for r in plan.records if r[0] == "shape")
            if len(plan.shape_records) > MAX_SHAPES:
                raise BSDLLimitError(f"the scene expands to more than {MAX_SHAPES} shapes", scene.objects[0].loc)
        except Unplannable:
            plan = False
        cache["plan"] = plan
    return plan or None


def _pose_with_plan(plan, frame: float) -> PosedScene:  # noqa: ANN001 - a PosePlan
    worlds = plan.worlds(frame)
    camera = None
    lights = []
    for r in plan.records:
        if r[0] == "camera":
            camera = _posed_camera(r[1], worlds[r[2]])
        elif r[0] == "light":
            lights.append(_posed_light(r[1], worlds[r[2]]))
    return PosedScene(float(frame), camera, tuple(lights), [plan.shape_records, worlds], plan.warnings, None,
                      _static_digest=_static_digest(plan))


def _static_digest(plan) -> str:  # noqa: ANN001 - a PosePlan
    """What a plan's frames share: every shape's type, path, parameters and material records, with
    the world matrices referred to by item index (they are hashed per frame)."""
    digest = getattr(plan, "static_digest", None)
    if digest is None:
        records = [[node.keyword, path, item, shape_params(node),
                    None if material is None else [[_plain(m) for m in material[0]], material[1]]]
                   for node, path, item, material in plan.shape_records]
        text = json.dumps(_rounded(records), sort_keys=True, separators=(",", ":"), default=_json_default)
        digest = plan.static_digest = hashlib.sha256(text.encode()).hexdigest()
    return digest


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



def shape_params(node: n.Object) -> dict[str, Any]:
    """A primitive's own parameters as written, in its local coordinates."""
    out: dict[str, Any] = {}
    for f in fields(node):
        if f.name in _COMMON_FIELDS:
            continue
        out[f.name] = _plain(getattr(node, f.name))
    return out


def _plain(value: Any) -> Any:
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    if isinstance(value, n.Node):
        return {"type": value.keyword, **{f.name: _plain(getattr(value, f.name)) for f in fields(value)
                                          if f.name not in ("keyword", "loc")}}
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


def to_json(posed: PosedScene) -> dict[str, Any]:
    """The `render-anim pose --json` object for one frame."""
    cam = posed.camera
    camera = None
    if cam is not None:
        camera = {"type": cam.type, "eye": cam.eye.tolist(), "lookat": cam.lookat.tolist(), "up": cam.up.tolist(),
                  "fov_deg": [float(cam.fov_deg[0]), float(cam.fov_deg[1])], "resolution": list(cam.resolution),
                  "background": list(cam.background), "to_world": _mat(cam.to_world)}
    lights = [{"type": lt.type, "luminance": lt.luminance, "color": list(lt.color),
               "position": None if lt.position is None else lt.position.tolist(), "to_world": _mat(lt.to_world)}
              for lt in posed.lights]
    shapes = [{"type": s.type, "path": s.path, "params": shape_params(s.node), "to_world": _mat(s.to_world),
               "bbox": {"min": lo.tolist(), "max": hi.tolist()}, "material": material_record(s.material)}
              for s in posed.shapes for lo, hi in (s.bbox,)]  # one box transform per shape
    out = {"frame": posed.frame, "camera": camera, "lights": lights, "shapes": shapes}
    if posed._hash:
        out["hash"] = posed._hash[0]
    return out
