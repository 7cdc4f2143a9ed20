"""The two ways to a pose give the same pose and the same hash: the object-by-object walker
(`pose(..., walk=True)`) and the compiled plan (the default), over random scene graphs and the
animated corpus; and the default-mode hashes are those recorded before the two shared one
traversal (output folders keep their fingerprints)."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import bsdl
from bsdl.functions import FUNCTION_NAMES
from bsdl.info import animation_window
from bsdl.plan import PosePlan
from bsdl.pose import PosedScene, pose, to_json

CORPUS = Path(__file__).resolve().parents[3] / "shared" / "corpus"
RECORDED = Path(__file__).resolve().parent / "data" / "pose_hashes_before_restructure.json"
FRAGMENTS = {"bike/material.bsdl3"}  # meant to be included (tests/bsdl/test_corpus.py)


def assert_same_pose(a: PosedScene, b: PosedScene) -> None:
    """Equal content, every matrix to the bit, and the one hash."""
    assert a.frame == b.frame and a.compat == b.compat
    assert a.warnings == b.warnings
    assert (a.camera is None) == (b.camera is None)
    if a.camera is not None:
        for name in ("type", "fov_deg", "resolution", "background", "fov_explicit"):
            assert getattr(a.camera, name) == getattr(b.camera, name), name
        for name in ("eye", "lookat", "up", "to_world"):
            assert np.array_equal(getattr(a.camera, name), getattr(b.camera, name)), name
    assert len(a.lights) == len(b.lights)
    for la, lb in zip(a.lights, b.lights):
        assert (la.type, la.luminance, la.color, la.radius) == (lb.type, lb.luminance, lb.color, lb.radius)
        assert np.array_equal(la.to_world, lb.to_world)
        assert (la.position is None and lb.position is None) or np.array_equal(la.position, lb.position)
    assert len(a.light_spheres) == len(b.light_spheres)
    for sa, sb in zip(a.light_spheres, b.light_spheres):
        assert (sa.radius, sa.on, sa.loc) == (sb.radius, sb.on, sb.loc)
        for name in ("center", "to_world", "position"):
            assert np.array_equal(getattr(sa, name), getattr(sb, name)), name
    assert a.extra_light_spheres == b.extra_light_spheres
    assert [s.path for s in a.shapes] == [s.path for s in b.shapes]
    for sa, sb in zip(a.shapes, b.shapes):
        assert sa.type == sb.type and sa.node == sb.node, sa.path
        assert np.array_equal(sa.to_world, sb.to_world), (sa.path, sa.to_world - sb.to_world)
        assert (sa.material is None) == (sb.material is None), sa.path
        if sa.material is not None:
            assert sa.material.materials == sb.material.materials, sa.path
            assert np.array_equal(sa.material.owner_to_world, sb.material.owner_to_world), sa.path
    assert np.array_equal(a.shape_worlds, b.shape_worlds)
    assert a.hash == b.hash
    assert to_json(a) == to_json(b)


# ------------------------------------------------------------------- random scene graphs

HEADER = """using 3D;
define m0 matte { diffuse [0.8, 0.2, 0.2]; }
define m1 phong { diffuse [0.1, 0.4, 0.1]; specular [0.5, 0.5, 0.5]; specpow 8; }
"""

coord = st.integers(-6, 6).map(lambda i: i / 2)
size = st.sampled_from([0.5, 1.0, 1.5, 2.5])
unit = st.sampled_from([0.0, 0.05, 0.1, 0.25, 0.5, 0.75, 1.0])


def vec(v: Any) -> str:
    return "[" + ", ".join(repr(float(x)) for x in v) + "]"


vec3 = st.tuples(coord, coord, coord)
axis3 = st.tuples(*[st.integers(-2, 2)] * 3)  # the zero axis too (a warning, no rotation)


@st.composite
def primitive(draw: st.DrawFn) -> str:
    kind = draw(st.sampled_from(["sphere", "box", "cylinder", "cone", "disc"]))
    p, q = draw(vec3), draw(vec3)
    if kind == "sphere":
        return f"sphere ({draw(size)}, {vec(p)})"
    if kind == "box":
        return f"box ({vec(p)}, {vec(tuple(x + 1 for x in q))})"
    if kind == "cylinder":
        return f"cylinder ({draw(size)}, {vec(p)}, {vec(tuple(x + 1 for x in p))})"
    if kind == "cone":
        return f"cone ({draw(size)}, {vec(p)}, {draw(size)}, {vec(tuple(x + 2 for x in p))})"
    return f"disc ({draw(size)}, {vec(p)}, [0, 0, 1])"


@st.composite
def attributes(draw: st.DrawFn) -> str:
    """A block of textures and transforms for an object (possibly empty)."""
    parts = []
    for _ in range(draw(st.integers(0, 3))):
        which = draw(st.sampled_from(["m0", "m1", "translate", "rotate", "scale"]))
        if which in ("m0", "m1"):
            parts.append(f"{which};")
        elif which == "translate":
            parts.append(f"translate {vec(draw(vec3))};")
        elif which == "rotate":
            parts.append(f"rotate{draw(st.sampled_from('XYZ'))} {draw(st.integers(-180, 180))};")
        else:
            parts.append(f"scale {vec(draw(st.tuples(size, size, size)))};")
    return " ".join(parts)


@st.composite
def action(draw: st.DrawFn, kind: str, centre: bool) -> str:
    S = draw(st.integers(-4, 10))
    E = S + draw(st.integers(-1, 12))  # E <= S is reset to 0, 1 (a warning)
    head = f"action ({S}, {E}, {draw(st.integers(0, 3))}, {draw(st.sampled_from([0, 0, 1.5, 3]))})"
    a, b = sorted((draw(unit), draw(unit)))
    fn = f'"{draw(st.sampled_from(FUNCTION_NAMES))}", {a}, {b}, {draw(st.sampled_from([0.0, 0.0, 0.125, 0.25]))}'
    body = {
        "move": f"direction ({vec(draw(vec3))}, {fn});",
        "grow": f"scalefactor ({vec(draw(st.tuples(size, size, size)))}, {fn});",
        "turn": f"alpha ({draw(st.integers(-360, 360))}, {fn}); axis {vec(draw(axis3))};",
        "shear": f"shearfactor ([{draw(coord)}, {draw(coord)}], {fn}); axis {vec(draw(axis3))};",
    }[kind]
    if kind != "move" and centre:
        body += f" center {vec(draw(vec3))};"
    return f"{head} {{ {body} }}"


@st.composite
def node(draw: st.DrawFn, depth: int = 0) -> tuple[str, bool]:
    """BSDL text of one object and whether anything in it animates."""
    kinds = ["primitive", "primitive", "list", "animation", "animation", "multiobject"] if depth < 3 else ["primitive"]
    kind = draw(st.sampled_from(kinds))
    if kind == "primitive":
        block = draw(attributes())
        return f"{draw(primitive())} {{ {block} }}" if block else f"{draw(primitive())};", False
    if kind == "list":
        children = [draw(node(depth + 1)) for _ in range(draw(st.integers(1, 3)))]
        return (f"list {{ {' '.join(t for t, _ in children)} {draw(attributes())} }}",
                any(animated for _, animated in children))
    if kind == "multiobject":
        child, animated = draw(node(depth + 1))
        counts = ", ".join(f"{draw(st.integers(1, 3))}, {vec(draw(vec3))}" for _ in range(draw(st.integers(1, 2))))
        return f"multiobject ({counts}) {{ {child} }}", animated
    anim = draw(st.sampled_from(["move", "grow", "turn", "shear"]))
    child, animated = draw(node(depth + 1))
    # A default centre that moves with an animated child is the walker's alone: give one there.
    actions = " ".join(draw(action(anim, centre=animated or draw(st.booleans())))
                       for _ in range(draw(st.integers(1, 2))))
    switch = draw(st.sampled_from(["", "", "", "off;"]))
    return f"{anim} {{ {actions} {switch} {child} }}", True


@st.composite
def scene_text(draw: st.DrawFn) -> str:
    objects = [draw(node()) for _ in range(draw(st.integers(1, 3)))]
    text = [t for t, _ in objects]
    camera = f"camera {{ perspective {{ eye {vec(draw(vec3))}; lookat [0, 0, 0.25]; up [0, 0, 1]; }} }}"
    # Off or on: the original draws its sphere either way (PosedScene.light_spheres).
    light = (f"pointLight (1, [1, 1, 1]) {{ position {vec(draw(vec3))}; radius {draw(size)}; "
             f"{draw(st.sampled_from(['', 'off;']))} }}")
    for extra in (camera, light):
        where = draw(st.integers(0, len(text)))
        if draw(st.booleans()):  # inside an animation, so that it moves
            extra = f"move {{ {draw(action('move', False))} list {{ {extra} }} }}"
        text.insert(where, extra)
    if draw(st.booleans()):  # a define used twice: instances share one animation state
        text.insert(0, f"define thing {objects[0][0]}")
        text += ["thing;", f"thing {{ translate {vec(draw(vec3))}; }}"]
    return HEADER + "\n".join(text) + "\n"


frames = st.one_of(st.integers(-80, 320).map(lambda i: i / 8), st.floats(-10, 40, allow_nan=False))


@settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                 HealthCheck.too_slow])
@given(text=scene_text(), at=st.lists(frames, min_size=1, max_size=3))
def test_walker_and_plan_give_the_same_pose_and_hash(tmp_path: Path, text: str, at: list[float]) -> None:
    path = tmp_path / "random.bsdl3"
    path.write_text(text)
    scene = bsdl.parse(path)
    cache: dict = {}
    walker_cache: dict = {}
    for frame in at:
        planned = pose(scene, frame, cache=cache)
        assert isinstance(cache["plan"], PosePlan), "the generated scenes are all plannable"
        assert_same_pose(planned, pose(scene, frame, walk=True, cache=walker_cache))
        assert_same_pose(planned, pose(scene, frame, walk=True))  # a fresh cache: same again


def test_light_spheres_of_on_and_off_lights_are_the_same_both_ways(tmp_path: Path) -> None:
    """Every point light's sphere, an off one inside an animation too (PosedScene.light_spheres)."""
    path = tmp_path / "lights.bsdl3"
    path.write_text(HEADER + """list {
  pointLight (1, [1,1,1]) { position [0,0,10]; }
  move { action (0, 10) { direction ([0,0,10]); }
    list { pointLight (.5, [1,1,1]) { position [1,0,0]; radius 2; off; } sphere (1, [0,0,0]) { m0; } } }
  translate [1,2,3];
}
""")
    scene = bsdl.parse(path)
    cache: dict = {}
    for frame in (-1.0, 0.0, 2.5, 10.0, 12.0):
        planned = pose(scene, frame, cache=cache)
        assert isinstance(cache["plan"], PosePlan)
        assert [s.on for s in planned.light_spheres] == [True, False] and planned.extra_light_spheres
        assert_same_pose(planned, pose(scene, frame, walk=True))


# ------------------------------------------------------------------------------- the corpus


_ANIMATION = re.compile(r"\b(grow|move|turn|shear|tumble|cycle|morph)\s*\{")


def corpus_scenes(animated: bool) -> list[Any]:
    """Corpus scenes with (or without) an animation node, as in tests/bsdl/test_pose.py."""
    if not CORPUS.is_dir():
        return [pytest.param(None, marks=pytest.mark.skip(reason=f"no corpus at {CORPUS}"))]
    out = []
    for p in sorted(CORPUS.rglob("*.bsdl3")):
        rel = str(p.relative_to(CORPUS))
        if rel not in FRAGMENTS and bool(_ANIMATION.search(p.read_text(errors="replace"))) == animated:
            big = p.stat().st_size > 100_000  # city/bern: 12,000 shapes, about 5 s
            out.append(pytest.param(p, id=rel, marks=[pytest.mark.integration] if big else []))
    return out


def spread(window: tuple[float, float, bool] | None, count: int = 30) -> list[float]:
    """`count` frames over the animation window, its ends and a little before and after."""
    lo, hi, _ = window or (0.0, 24.0, False)
    hi = hi if math.isfinite(hi) and hi > lo else lo + 24
    inner = [lo + (hi - lo) * k / (count - 3) for k in range(count - 2)]
    return [lo - 2.75, *inner, hi + 3.125]


@pytest.mark.parametrize("path", corpus_scenes(animated=True))
def test_animated_corpus_scene_same_pose_and_hash_both_ways(path: Path) -> None:
    scene = bsdl.parse(path)
    cache: dict = {}
    walker_cache: dict = {}
    for frame in spread(animation_window(scene)):
        assert_same_pose(pose(scene, frame, cache=cache), pose(scene, frame, walk=True, cache=walker_cache))


@pytest.mark.parametrize("path", corpus_scenes(animated=False))
def test_static_corpus_scene_same_pose_and_hash_both_ways(path: Path) -> None:
    scene = bsdl.parse(path)
    assert_same_pose(pose(scene, 0.0), pose(scene, 0.0, walk=True))


# ----------------------------------------------------------------- hashes on record


def recorded() -> list[Any]:
    """(mode, scene, {frame: hash}) for every record: "default" (the plan; the walker must agree),
    "booga" (--compat booga, the walker's alone), "default_walker_only" (a scene only the walker
    can pose, a cycle here)."""
    data = json.loads(RECORDED.read_text())
    return [pytest.param(mode, rel, frames, id=f"{mode}-{rel}")
            for mode in ("default", "booga", "default_walker_only") for rel, frames in sorted(data[mode].items())]


@pytest.mark.parametrize(("mode", "rel", "hashes"), recorded())
def test_hashes_are_the_ones_recorded_before_the_shared_traversal(mode: str, rel: str, hashes: dict) -> None:
    """Output folders keep their fingerprints: neither the plan's hashes nor the walker-only
    ones (booga, cycle scenes) changed, and the walker gives the plan's where both can pose."""
    if not CORPUS.is_dir():
        pytest.skip(f"no corpus at {CORPUS}")
    scene = bsdl.parse(CORPUS / rel)
    cache: dict = {}
    for frame, expected in hashes.items():
        assert pose(scene, float(frame), compat="booga" if mode == "booga" else None, cache=cache).hash == expected, frame
        if mode == "default":
            assert pose(scene, float(frame), walk=True).hash == expected, frame
