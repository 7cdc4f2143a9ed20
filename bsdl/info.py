"""A summary of a parsed scene: camera, lights, counts, animation windows, warnings (`render-anim info`)."""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

from . import nodes as n


def iter_nodes(roots: tuple[n.Object, ...], *, unique: bool = True):  # noqa: ANN201 - yields (node, depth)
    """Depth-first pre-order over objects, following instances into their definitions.
    Iterative, so no scene can exhaust Python's recursion limit. With `unique` (the default)
    a node shared by several instances is visited once, at its first use: definitions used
    inside definitions can multiply the paths exponentially (2^40 uses of a ball)."""
    stack = [(obj, 0) for obj in reversed(roots)]
    seen: set[int] = set()
    while stack:
        node, depth = stack.pop()
        if unique:
            if id(node) in seen:
                continue
            seen.add(id(node))
        yield node, depth
        stack.extend((child, depth + 1) for child in reversed(node.children))


def expanded_shape_count(roots: tuple[n.Object, ...]) -> int:
    """How many primitives the scene expands to with every use of a definition (memoised)."""
    return sum(count_objects(roots).primitives.values())


def first_camera(scene: n.Scene) -> n.Camera | None:
    """The camera the renderer uses: the first one in scene order that is on."""
    for node, _ in iter_nodes(scene.objects):
        if isinstance(node, n.Camera) and node.on:
            return node
    return None


def derived_fov(viewing: n.Viewing) -> tuple[float, float]:
    """(horizontal, vertical) field of view in degrees; one value means square pixels."""
    h = viewing.fov[0]
    if len(viewing.fov) > 1:
        return h, viewing.fov[1]
    w, hres = viewing.resolution
    v = 2.0 * math.degrees(math.atan(hres * math.tan(math.radians(h) / 2.0) / w))
    return h, v


def _material_kinds(material: n.Material, counts: Counter) -> None:
    counts[material.keyword if type(material).__name__ != "TextureList" else "texture"] += 1
    if isinstance(material, n.TextureList):
        for m in material.items:
            _material_kinds(m, counts)
    elif isinstance(material, n.Checker):
        for m in (material.even, material.odd):
            if m is not None:
                _material_kinds(m, counts)


@dataclass(slots=True)
class _Counts:
    primitives: Counter = field(default_factory=Counter)
    materials: Counter = field(default_factory=Counter)
    buildings: int = 0  # expanded buildings (the building system's `building`), every use counted
    in_buildings: Counter = field(default_factory=Counter)  # the primitives they expanded into


def count_objects(roots: tuple[n.Object, ...]) -> _Counts:
    """Counts per primitive and material keyword, with every use of a definition counted.

    A definition used inside definitions can be used exponentially often, so uses are counted,
    not visited: one pass collects the graph's nodes and how many edges enter each, a second
    (Kahn's order: a node after every node that uses it) adds each node's uses to its children's.
    Linear in the nodes, with plain integers (a Counter per node cost 0.19 s on Bern)."""
    nodes: dict[int, n.Object] = {}
    entering: dict[int, int] = {}
    stack = list(roots)
    while stack:
        node = stack.pop()
        if id(node) in nodes:
            continue
        nodes[id(node)] = node
        for child in node.children:
            entering[id(child)] = entering.get(id(child), 0) + 1
            if id(child) not in nodes:
                stack.append(child)
    uses: dict[int, int] = {}
    for r in roots:
        uses[id(r)] = uses.get(id(r), 0) + 1
    ready = [node for key, node in nodes.items() if not entering.get(key)]
    inside: dict[int, int] = {}  # of a node's uses, those inside an expanded building
    total = _Counts()
    kinds_of: dict[int, Counter] = {}  # per material object: its kinds (materials are shared too)
    while ready:
        node = ready.pop()
        count = uses.get(id(node), 0)
        within = inside.get(id(node), 0)
        if node.keyword == "building" and not isinstance(node, n.BuildingPart):  # bsdl.building's output
            total.buildings += count
            within = count
        if isinstance(node, (n.Primitive, n.BuildingPart)):
            total.primitives[node.keyword] += count
            if within:
                total.in_buildings[node.keyword] += within
        for m in node.materials:
            kinds = kinds_of.get(id(m))
            if kinds is None:
                kinds = kinds_of[id(m)] = Counter()
                _material_kinds(m, kinds)
            for kind, k in kinds.items():
                total.materials[kind] += k * count
        for child in node.children:
            key = id(child)
            uses[key] = uses.get(key, 0) + count
            if within:
                inside[key] = inside.get(key, 0) + within
            entering[key] -= 1
            if not entering[key]:
                ready.append(child)
    total.primitives = Counter({k: v for k, v in total.primitives.items() if v})
    total.materials = Counter({k: v for k, v in total.materials.items() if v})
    total.in_buildings = Counter({k: v for k, v in total.in_buildings.items() if v})
    return total


def action_window(action: n.Action) -> tuple[float, float, float | None]:
    """(start, end, period) of an action: the frames during which it changes. For an action that
    repeats forever (times 0 after the original's truncation) `end` is one period after the start
    and `period` is set; otherwise period is None."""
    s, e = action.startframe, action.endframe
    if not s < e:
        s, e = 0.0, 1.0  # the original resets an empty window (quirk Q15)
    times = int(action.times) if action.times >= 0 else 1
    wait = max(action.wait, 0.0)
    if "tumblepath" in action.kinds or times == 1:
        return s, e, None
    if times == 0:
        return s, s + (e - s) + wait, (e - s) + wait
    return s, s + times * (e - s) + (times - 1) * wait, None


def _common_period(periods: list[float]) -> float:
    """The least common multiple of the periods (as fractions); the largest one if that would
    exceed 10,000 frames (incommensurate cycles have no useful common loop)."""
    fracs = [Fraction(p).limit_denominator(1000) for p in periods]
    result = fracs[0]
    for f in fracs[1:]:
        result = Fraction(math.lcm(result.numerator * f.denominator, f.numerator * result.denominator),
                          result.denominator * f.denominator)
        if result > 10_000:
            return max(periods)
    return float(result)


def animation_window(scene: n.Scene) -> tuple[float, float, bool] | None:
    """The frame window [start, end) the scene's animation spans and whether it loops, or None
    for a static scene. For actions that repeat forever the window is one common cycle (the swing:
    frames 0 to 24, as the thesis recorded it)."""
    starts: list[float] = []
    ends: list[float] = []
    periods: list[float] = []
    for node, _ in iter_nodes(scene.objects):
        if isinstance(node, n.Animation) and node.on:
            for a in node.actions:
                s, e, period = action_window(a)
                starts.append(s)
                if period is None:
                    ends.append(e)
                else:
                    periods.append(period)
    if not starts:
        return None
    lo = min(starts)
    hi = max(ends) if ends else -math.inf
    if periods:
        hi = max(hi, lo + _common_period(periods))
    return lo, hi, bool(periods)


def _vec(v: tuple) -> list[float]:
    return [float(x) for x in v]


def summarize(scene: n.Scene) -> dict[str, Any]:
    """A JSON-ready summary of a parsed scene."""
    cam = first_camera(scene)
    camera: dict[str, Any] | None = None
    if cam is not None and cam.viewing is not None:
        v = cam.viewing
        camera = {"type": v.keyword, "eye": _vec(v.eye), "lookat": _vec(v.lookat), "up": _vec(v.up),
                  "fov_deg": list(derived_fov(v)), "resolution": list(v.resolution),
                  "background": _vec(cam.background), "at": str(cam.loc)}
    lights = []
    animations = []
    shaders: dict[tuple, dict[str, Any]] = {}
    unsupported: Counter = Counter()
    for node, _ in iter_nodes(scene.objects):
        if isinstance(node, n.Light):
            entry: dict[str, Any] = {"type": node.keyword, "luminance": node.luminance, "color": _vec(node.color),
                                     "on": node.on, "at": str(node.loc)}
            if isinstance(node, n.PointLight):
                entry["position"] = _vec(node.position)
            lights.append(entry)
        elif isinstance(node, n.Animation):
            animations.append({
                "type": node.keyword, "at": str(node.loc), "on": node.on, "name": node.name,
                "actions": [{"frames": [a.startframe, a.endframe], "times": a.times, "wait": a.wait,
                             "kinds": list(a.kinds), "function": a.function.name,
                             "window": [_json_float(x) for x in window[:2]], "repeats_forever": window[2] is not None}
                            for a in node.actions for window in (action_window(a),)],
            })
        if isinstance(node, (n.UrlProxy,)):
            unsupported["url proxies (not fetched)"] += 1
        for m in n.materials_within(node.materials):
            if isinstance(m, n.Shader):
                shaders.setdefault((m.program, m.program_path, _arguments(m.arguments), str(m.loc)), {
                    "program": m.program, "path": m.program_path, "arguments": list(_arguments(m.arguments)),
                    "at": str(m.loc)})
    counts = count_objects(scene.objects)
    window = animation_window(scene)
    return {
        "file": scene.path,
        "preprocessor": scene.preprocessor,
        "bytes": scene.source_bytes,
        "camera": camera,
        "lights": lights,
        "primitives": dict(sorted(counts.primitives.items())),
        "buildings": {"count": counts.buildings, "expanded_into": dict(sorted(counts.in_buildings.items()))},
        "materials": dict(sorted(counts.materials.items())),
        "animations": animations,
        "frame_window": None if window is None else [window[0], window[1]],
        "loops": bool(window and window[2]),
        "shaders": list(shaders.values()),
        "unsupported": dict(unsupported),
        "includes": list(scene.includes),
        "warnings": [{"message": w.message, "file": w.loc.file, "line": w.loc.line, "column": w.loc.column,
                      "category": w.category.__name__} for w in scene.warnings],
    }


def _arguments(values: tuple) -> tuple:
    return tuple(tuple(v) if isinstance(v, (list, tuple)) else v for v in values)


def _json_float(x: float) -> float | str:
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return x
