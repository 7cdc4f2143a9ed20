"""BSDL material records -> Mitsuba dicts. See the package docstring for the rules and why.

Plain data except checkers, which carry a mi.TensorXf grid and a mi.ScalarTransform4f (mitsuba
is imported lazily there; the caller has set the variant).
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from bsdl import nodes as n
from bsdl.pose import PosedMaterial

from .colours import linear_colour
from .plugins import CELL_NUDGE, UNLIT_SAMPLING_WEIGHT, matrix_string

EMITTER_KEY = "__emitter__"
FALLBACK_GREY = (0.5, 0.5, 0.5)
Color = tuple[float, float, float]


def _rgb(c: Sequence[float]) -> dict:
    return {"type": "rgb", "value": [float(x) for x in c]}


def _black() -> dict:
    return {"type": "diffuse", "reflectance": _rgb((0.0, 0.0, 0.0))}


def _diffuse(reflectance: dict) -> dict:
    return {"type": "diffuse", "reflectance": reflectance}


def _mirror() -> dict:
    return {"type": "conductor", "material": "none"}


def _mat4(m: n.Mat4) -> np.ndarray:
    return np.array(m, dtype=float).reshape(4, 4)


def _rounded(m: np.ndarray) -> tuple[float, ...]:
    """Matrix entries for a key: 10 significant digits, so last-bit noise does not split groups."""
    return tuple(float(f"{x:.10g}") + 0.0 for x in m.reshape(-1))


@dataclass(frozen=True, slots=True)
class _Context:
    owner_to_world: np.ndarray
    background: Color
    ambient: Color | None
    python_plugins: bool
    keys_only: bool = False  # material_key: skip building dicts (no mitsuba, no files)
    srgb: bool = False  # material colours are sRGB-encoded values, decoded to linear (bsdf_for)


@dataclass(slots=True)
class _Built:
    bsdf: dict
    emission: dict | None  # a texture dict, or None when the surface emits nothing
    key: tuple


# ------------------------------------------------------------------------------ resolution


def _is_noop(m: n.Material) -> bool:
    """A polygonmapper without a readable image passes the incoming colour through unchanged."""
    return isinstance(m, n.PolygonMapper) and not (m.image_path and os.path.isfile(m.image_path))


def _effective(items: Sequence[n.Material], to_owner: np.ndarray) -> tuple[n.Material, np.ndarray] | None:
    """The texture that decides the colour (BOOGA applies them in order and each overwrites, so the
    last one wins) and its texture-to-owner matrix; `texture` lists are flattened, their transform
    composed with their items'."""
    for m in reversed(items):
        if isinstance(m, n.TextureList):
            inner = _effective(m.items, to_owner @ _mat4(m.transform))
            if inner is not None:
                return inner
        elif not _is_noop(m):
            return m, to_owner @ _mat4(m.transform)
    return None


def _reachable(items: Sequence[n.Material]) -> list[n.Material]:
    """The effective texture and, for checkers, everything its cells use (for warnings)."""
    found = _effective(items, np.eye(4))
    if found is None:
        return []
    out = [found[0]]
    if isinstance(found[0], n.Checker):
        for side in (found[0].even, found[0].odd):
            if side is not None:
                out.extend(_reachable((side,)))
    return out


def _flatten(items: Sequence[n.Material]) -> list[n.Material]:
    out: list[n.Material] = []
    for m in items:
        out.extend(_flatten(m.items) if isinstance(m, n.TextureList) else [m])
    return out


# ------------------------------------------------------------------------------ colours


def _unit(x: float) -> float:
    return min(max(float(x), 0.0), 1.0)


def _colour(color: Sequence[float], ctx: _Context) -> list[float]:
    """A BSDL colour as the renderer's linear value (decoded when ctx.srgb)."""
    return linear_colour(color, ctx.srgb)


def _reflectance(color: Sequence[float], ctx: _Context) -> dict:
    """A BSDL colour used as a reflectance: clamped to [0, 1] (Mitsuba refuses others: a surface
    cannot reflect more light than it receives; `range_warnings` tells the user), then decoded."""
    return _rgb(_colour([_unit(c) for c in color], ctx))


def _clamped(values: Sequence[float]) -> list[float] | None:
    """The values clamped to [0, 1], or None when they are inside already."""
    return None if all(0.0 <= float(v) <= 1.0 for v in values) else [_unit(v) for v in values]


def _numbers(values: Sequence[float]) -> str:
    return "[" + ", ".join(f"{float(v):g}" for v in values) + "]" if len(values) > 1 else f"{float(values[0]):g}"


_REFLECTS = "a surface cannot reflect more light than it receives"
_GLASS = "Mitsuba's glass needs a positive index"


def _range_problems(m: n.Material) -> list[tuple[str, str]]:
    """What of `m` lies outside what the path tracer's BSDFs accept, what it becomes, and why."""
    checked: list[tuple[str, Sequence[float]]] = []
    if isinstance(m, (n.Matte, n.Phong, n.Whitted)):
        checked.append(("diffuse", m.diffuse))
    if isinstance(m, n.Whitted):
        checked += [("reflectivity", (m.reflectivity,)), ("transparency", (m.transparency,))]
    if isinstance(m, n.PolygonMapper):
        checked.append(("reflectivity", (m.reflectivity,)))
    problems = [(f"{name} {_numbers(values)} to {_numbers(fixed)}", _REFLECTS) for name, values in checked
                if (fixed := _clamped(values)) is not None]
    if isinstance(m, n.Whitted) and m.transparency > 0.0 and m.refraction_index <= 0.0:
        problems.append((f"refractionIndex {float(m.refraction_index):g} to 1", _GLASS))
    return problems


# ------------------------------------------------------------------------------ pieces


def _emission(color: Sequence[float]) -> dict | None:
    return _rgb(color) if any(float(c) > 0.0 for c in color) else None


def _ambient_emission(ka: Sequence[float], ctx: _Context) -> dict | None:
    if ctx.ambient is None:
        return None
    return _emission([a * b for a, b in zip(_colour(ka, ctx), ctx.ambient, strict=True)])


def _phong(kd: dict, specpow: int, ks: Sequence[float], ctx: _Context) -> dict:
    """Classic Phong with linear `ks` (unbounded: BOOGA's highlight is not energy-normalised, and
    `boogaphong` takes any value; only the built-in stand-in needs [0, 1])."""
    if not ctx.python_plugins:
        # Built-in stand-in: Beckmann alpha = sqrt(2/(n+2)) matches the lobe width; the highlight is
        # much weaker (Fresnel-weighted coating), see the package docstring.
        alpha = math.sqrt(2.0 / (max(int(specpow), 0) + 2.0))
        return {"type": "roughplastic", "distribution": "beckmann", "alpha": alpha, "diffuse_reflectance": kd,
                "specular_reflectance": _rgb([_unit(s) for s in ks])}
    return {"type": "boogaphong", "kd": kd, "ks": _rgb(ks), "n": float(specpow), "absolute": True}


def _whitted_bsdf(m: n.Whitted, ctx: _Context) -> dict:
    # Blend weights must lie in [0, 1] and Mitsuba's dielectric needs a positive index.
    r, t = _unit(m.reflectivity), _unit(m.transparency)
    index = float(m.refraction_index) if m.refraction_index > 0.0 else 1.0
    diffuse = _diffuse(_reflectance(m.diffuse, ctx))
    glass = {"type": "dielectric", "int_ior": index, "ext_ior": 1.0}
    if ctx.python_plugins and (r > 0.0 or t > 0.0):
        # BOOGA's miss rule: r and t count only where their ray hits something (the plugin tests).
        return {"type": "boogawhitted", "reflectivity": r, "transparency": t, "eta": index,
                "diffuse": diffuse, **({"mirror": _mirror()} if r > 0.0 else {}), **({"glass": glass} if t > 0.0 else {})}
    wd = (1.0 - r) * (1.0 - t)
    total = wd + r + t  # = 1 + r*t: BOOGA's weights, normalised so that no energy is created
    parts = [(w / total, b) for w, b in ((wd, diffuse), (r, _mirror()), (t, glass)) if w > 0.0]
    weight, bsdf = parts[0]  # wd + r + t > 0 always
    for w, nxt in parts[1:]:
        weight += w
        bsdf = {"type": "blendbsdf", "weight": w / weight, "bsdf_0": bsdf, "bsdf_1": nxt}
    return bsdf


def _parity_grid(value_even_cell, value_odd_cell, channels: int):
    """A 2x2x2 (z, y, x, c) grid: cells with odd x+y+z (BOOGA's k odd) hold `value_even_cell`."""
    g = np.zeros((2, 2, 2, channels), dtype=np.float32)
    for z in range(2):
        for y in range(2):
            for x in range(2):
                g[z, y, x] = value_even_cell if (x + y + z) % 2 else value_odd_cell
    return g


def _cell_volume(grid: np.ndarray, tex_to_world: np.ndarray) -> dict:
    """A built-in `volume` texture repeating `grid` over texture space, one cell per 0.5 units."""
    import mitsuba as mi

    nudge = np.eye(4)
    nudge[:3, 3] = -0.5 * CELL_NUDGE  # grid coordinate = texture point + nudge (see CELL_NUDGE)
    return {"type": "volume",
            "volume": {"type": "gridvolume", "data": mi.TensorXf(grid), "filter_type": "nearest",
                       "wrap_mode": "repeat", "to_world": mi.ScalarTransform4f((tex_to_world @ nudge).tolist())}}


def _checker(m: n.Checker, to_owner: np.ndarray, ctx: _Context) -> _Built:
    tex_to_world = ctx.owner_to_world @ to_owner
    to_texture = np.linalg.inv(tex_to_world)
    even, odd = (_build((s,) if s is not None else (), to_owner, ctx) for s in (m.even, m.odd))
    key = ("checker", _rounded(to_texture), even.key, odd.key)
    if ctx.keys_only:
        return _Built({}, None, key)
    if even.key == odd.key:
        return _Built(even.bsdf, even.emission, key)
    weight = _cell_volume(_parity_grid(1.0, 0.0, 1), tex_to_world)  # 1 -> bsdf_1 = even
    bsdf = {"type": "blendbsdf", "weight": weight, "bsdf_0": odd.bsdf, "bsdf_1": even.bsdf}
    emission = None
    if even.emission is not None or odd.emission is not None:
        sides = [e or _rgb((0.0, 0.0, 0.0)) for e in (even.emission, odd.emission)]
        if all(e["type"] == "rgb" for e in sides):
            emission = _cell_volume(_parity_grid(sides[0]["value"], sides[1]["value"], 3), tex_to_world)
        else:  # a checker inside a checker: a cell choice between two textures
            emission = {"type": "boogachecker_texture", "to_texture": matrix_string(to_texture),
                        "even": sides[0], "odd": sides[1]}
    return _Built(bsdf, emission, key)


def _polygonmapper(m: n.PolygonMapper, to_owner: np.ndarray, ctx: _Context) -> _Built:
    to_texture = np.linalg.inv(ctx.owner_to_world @ to_owner)
    r = _unit(m.reflectivity)  # a blend weight
    key = ("polygonmapper", m.image_path, float(m.xratio), float(m.yratio), float(m.beta), tuple(m.displacement),
           None if m.normal is None else tuple(m.normal), tuple(m.ambient), tuple(m.specular), int(m.specpow), r,
           _rounded(to_texture))
    if ctx.keys_only:
        return _Built({}, None, key)
    if ctx.python_plugins:
        texture = {"type": "boogaplanar", "filename": m.image_path, "to_texture": matrix_string(to_texture),
                   "xratio": float(m.xratio), "yratio": float(m.yratio), "beta": float(m.beta),
                   "dx": float(m.displacement[0]), "dy": float(m.displacement[1]), "srgb": ctx.srgb}
        if m.normal is not None:
            texture["normal"] = " ".join(repr(float(x)) for x in m.normal)
    else:
        from .images import load_rgb

        # No projection: the mean colour (of the decoded image, like the plugin's lookups).
        texture = _rgb(load_rgb(m.image_path, linear=ctx.srgb).reshape(-1, 3).mean(axis=0))
    if r > 0.0:
        # colour = (1-r)*T*lights + r*C_r + Ks*|R.V|^n: the blend scales the lit part by (1-r),
        # so its ks is divided by (1-r) to keep Ks whole (r = 1 leaves the mirror only).
        if r < 1.0 and any(m.specular):
            lit = _phong(texture, m.specpow, [s / (1.0 - r) for s in _colour(m.specular, ctx)], ctx)
        else:
            lit = _diffuse(texture)
        bsdf = {"type": "blendbsdf", "weight": r, "bsdf_0": lit, "bsdf_1": _mirror()}
    else:
        bsdf = _diffuse(texture)  # `specular` only acts with reflectivity > 0 (reference 10.1)
    return _Built(bsdf, _ambient_emission(m.ambient, ctx), key)


def _build(items: Sequence[n.Material], to_owner: np.ndarray, ctx: _Context) -> _Built:
    to_owner_in = to_owner
    found = _effective(items, to_owner)
    if found is None:
        return _Built(_black(), _emission(ctx.background), ("background",))
    m, to_owner = found
    if isinstance(m, n.Constant):
        return _Built(_black(), _emission(_colour(m.color, ctx)), ("constant", tuple(m.color)))
    if isinstance(m, n.Matte):
        return _Built(_diffuse(_reflectance(m.diffuse, ctx)), _ambient_emission(m.ambient, ctx),
                      ("matte", tuple(m.ambient), tuple(m.diffuse)))
    if isinstance(m, n.Phong):
        key = ("phong", tuple(m.ambient), tuple(m.diffuse), tuple(m.specular), int(m.specpow))
        kd = _reflectance(m.diffuse, ctx)
        # No specular: the built-in diffuse is the same BRDF and the fastest.
        bsdf = _phong(kd, m.specpow, _colour(m.specular, ctx), ctx) if any(m.specular) else _diffuse(kd)
        return _Built(bsdf, _ambient_emission(m.ambient, ctx), key)
    if isinstance(m, n.Whitted):
        key = ("whitted", tuple(m.ambient), tuple(m.diffuse), float(m.reflectivity), float(m.transparency),
               float(m.refraction_index))
        return _Built(_whitted_bsdf(m, ctx), _ambient_emission(m.ambient, ctx), key)
    if isinstance(m, n.Checker):
        return _checker(m, to_owner, ctx)
    if isinstance(m, n.PolygonMapper):
        return _polygonmapper(m, to_owner, ctx)
    if isinstance(m, n.Shader) and _readable(m):
        return _shader_chain(items, to_owner_in, ctx)
    # A shader whose program is missing (and any texture without a mapping): visible, and
    # reported by fallback_reason.
    return _Built(_diffuse(_reflectance(FALLBACK_GREY, ctx)), None, ("fallback",))


# ------------------------------------------------------------------------------ shader programs


def _readable(m: n.Shader) -> bool:
    return bool(m.program_path) and os.path.isfile(m.program_path)


def _placed(items: Sequence[n.Material], to_owner: np.ndarray) -> list[tuple[n.Material, np.ndarray]]:
    """The textures in the order BOOGA applies them, lists flattened, with their texture-to-owner
    matrices; no-ops (polygonmappers without an image) left out."""
    out: list[tuple[n.Material, np.ndarray]] = []
    for m in items:
        if isinstance(m, n.TextureList):
            out.extend(_placed(m.items, to_owner @ _mat4(m.transform)))
        elif not _is_noop(m):
            out.append((m, to_owner @ _mat4(m.transform)))
    return out


_LIT_TEXTURES = (n.Matte, n.Phong, n.Whitted, n.PolygonMapper)


def _encoded(color: Sequence[float], ctx: _Context) -> list[float]:
    """A linear colour (the background) as the encoded value programs compute with (ctx.srgb)."""
    if not ctx.srgb:
        return [float(c) for c in color]
    x = np.asarray(color, dtype=float)
    return [float(c) for c in np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.maximum(x, 0.0) ** (1 / 2.4) - 0.055)]


def shader_search(m: n.Shader) -> list[str]:
    """Where a program's nested programs and images are looked up after its own folder."""
    return [os.path.dirname(m.program_path or m.loc.file), os.getcwd()]


def load_shader_program(m: n.Shader):  # noqa: ANN201 - a materials.bsl.Compiled
    """The compiled program of a shader texture (cached per process); raises BSLError (a BSDLError
    naming the .bsl position and the scene line that uses it)."""
    from .bsl import load_program

    return load_program(m.program_path, m.arguments, used_at=m.loc, search=shader_search(m))


def _shader_chain(items: Sequence[n.Material], to_owner: np.ndarray, ctx: _Context) -> _Built:
    """The trailing run of shader textures: each program's colour is the next one's `Col`, the first
    gets the colour the texture before them hands on (its diffuse colour, a constant's colour, else
    the background). Lit (a `diffuse` BSDF of the `boogashader` albedo) where any program lights or
    a lit texture came before; else an unlit emitter of the colour over a black BSDF; trace() makes
    it a `mask` of the opacity (README "Shader programs in the path tracer")."""
    placed = _placed(items, to_owner)
    first = len(placed)
    while first > 0 and isinstance(placed[first - 1][0], n.Shader) and _readable(placed[first - 1][0]):
        first -= 1
    shaders = placed[first:]
    before = placed[first - 1][0] if first > 0 else None
    if isinstance(before, n.Constant):
        start = [float(c) for c in before.color]
    elif isinstance(before, (n.Matte, n.Phong, n.Whitted)):
        start = [float(c) for c in before.diffuse]
    else:
        start = _encoded(ctx.background, ctx)
    world_to_owner = np.linalg.inv(ctx.owner_to_world)
    steps = [{"path": os.path.abspath(m.program_path), "arguments": [list(a) if isinstance(a, tuple) else a
                                                                      for a in m.arguments],
              "search": shader_search(m), "loc": [m.loc.file, m.loc.line, m.loc.column],
              "to_object": matrix_string(world_to_owner), "to_texture": matrix_string(np.linalg.inv(placed_to)),
              "centre": [0.0, 0.0, 0.0]} for m, placed_to in shaders]
    key = ("shader", tuple(start), ctx.srgb,
           tuple((s["path"], repr(s["arguments"]), _rounded(world_to_owner), _rounded(np.linalg.inv(t)))
                 for s, (_, t) in zip(steps, shaders, strict=True)))
    if ctx.keys_only:
        return _Built({}, None, key)
    programs = [load_shader_program(m) for m, _ in shaders]
    for program, (_, placed_to) in zip(programs, shaders, strict=True):
        _probe(program, world_to_owner, np.linalg.inv(placed_to))
    lit = any(p.lit for p in programs) or isinstance(before, _LIT_TEXTURES)
    traces = any(p.traces for p in programs)
    import json

    chain = json.dumps({"start": start, "lit": lit, "srgb": ctx.srgb, "steps": steps})

    def texture(mode: str) -> dict:
        return {"type": "boogashader", "chain": chain, "mode": mode}

    bsdf = _diffuse(texture("albedo")) if lit else _black()
    if traces:
        bsdf = {"type": "mask", "opacity": texture("opacity"), "bsdf": bsdf}
    return _Built(bsdf, None if lit else texture("radiance"), key)


def _probe(program, world_to_object: np.ndarray, object_to_texture: np.ndarray) -> None:  # noqa: ANN001
    """Run the program once on one point (drjit.scalar) as the path tracer would: what it cannot
    do there (a loop) is a BSLError now, naming the program, and not an exception inside Mitsuba."""
    import drjit as dr

    from .bsl.path_host import PathFrame, PathHost

    m = dr.scalar
    frame = PathFrame(world_to_object, object_to_texture, (0.0, 0.0, 0.0), program.images)
    p, nrm = m.Array3f64(0.0, 0.0, 1.0), m.Array3f64(0.0, 0.0, 1.0)
    host = PathHost(m, frame, p, nrm, nrm, 0.0)
    program.run(host, m.Array3f(0.5, 0.5, 0.5), p, nrm, m.Array3f64(0.0, 0.0, 2.0), m.Array3f64(0.0, 0.0, -1.0))


# ------------------------------------------------------------------------------ public API


def bsdf_for(material: PosedMaterial | None, background: Sequence[float], ambient: Sequence[float] | None = None,
             *, python_plugins: bool = True, srgb: bool = False) -> dict:
    """A Mitsuba BSDF dict for `load_dict`. When the surface shows an unlit colour (constant, no
    material, Ka*A given `ambient` from `ambient_radiance`) it also holds EMITTER_KEY: an emitter
    dict the caller must pop (`split_emitter`) and attach to the shape as its "emitter".
    `python_plugins=False` uses built-in plugins only (faster in scalar variants, less faithful).
    `srgb=True` reads the material's colours (and images) as sRGB-encoded values and decodes them
    (`srgb_to_linear`); `background` and `ambient` are used as given (linear: decode them first).
    Reflectances outside [0, 1] are clamped either way (`range_warnings` says which)."""
    ctx = _Context(np.eye(4) if material is None else np.asarray(material.owner_to_world, dtype=float),
                   tuple(float(c) for c in background), None if ambient is None else tuple(float(c) for c in ambient),
                   python_plugins, srgb=srgb)
    built = _build(() if material is None else material.materials, np.eye(4), ctx)
    bsdf = dict(built.bsdf)
    if built.emission is not None:
        # A program's colour needs its Python texture anyway; the built-in `area` emitter would light
        # the neighbours with it and cannot sample it on meshes without UVs.
        kind = "boogaunlit" if python_plugins or built.emission.get("type") == "boogashader" else "area"
        bsdf[EMITTER_KEY] = {"type": kind, "radiance": built.emission, "sampling_weight": UNLIT_SAMPLING_WEIGHT}
    return bsdf


def split_emitter(bsdf: dict) -> tuple[dict, dict | None]:
    """(the BSDF dict without EMITTER_KEY, the emitter dict or None); the argument is not changed."""
    return {k: v for k, v in bsdf.items() if k != EMITTER_KEY}, bsdf.get(EMITTER_KEY)


def material_key(material: PosedMaterial | None) -> tuple:
    """Hashable; shapes with equal keys get equal dicts from `bsdf_for` (for one background and
    ambient). Texture-space matrices are part of it only for checker and polygonmapper."""
    if material is None:
        return ("background",)
    ctx = _Context(np.asarray(material.owner_to_world, dtype=float), (0.0, 0.0, 0.0), None, True, keys_only=True)
    return _build(material.materials, np.eye(4), ctx).key


def ambient_radiance(ambient_lights: Sequence[tuple[float, Sequence[float]]]) -> list[float] | None:
    """A = sum of luminance * colour over the ambient lights (pass only those that are on); None
    without any. Give it to `bsdf_for(..., ambient=A)`, which adds Ka*A to every material."""
    if not ambient_lights:
        return None
    total = [0.0, 0.0, 0.0]
    for luminance, color in ambient_lights:
        for i in range(3):
            total[i] += float(luminance) * float(color[i])
    return total


def range_warnings(material: PosedMaterial | None) -> list[str]:
    """One warning per texture of `material` (those that decide its colour) with values the path
    tracer's BSDFs cannot take (reflectances outside [0, 1]: BSDL allows `diffuse [1,.5,3]`), each
    naming the texture's file and line and what it is rendered as. Emission is never clamped."""
    if material is None:
        return []
    out = []
    for m in dict.fromkeys(_reachable(material.materials)):  # a cell used twice is said once
        problems = _range_problems(m)
        if problems:
            why = "; ".join(dict.fromkeys(reason for _, reason in problems))
            out.append(f"{m.loc}: {m.keyword}: the path tracer clamps {', '.join(p for p, _ in problems)} ({why})")
    return out


def fallback_reason(material: PosedMaterial | None) -> str | None:
    """Why `bsdf_for` renders this material only approximately (for a warning), or None."""
    if material is None:
        return None
    reasons: list[str] = []
    for m in _flatten(material.materials):
        if isinstance(m, n.PolygonMapper) and m.image and _is_noop(m):
            reasons.append(f"{m.loc}: polygonmapper image {m.image!r} not found or unreadable; "
                           "it leaves the colour unchanged")
    reachable = _reachable(material.materials)
    for m in reachable:
        if isinstance(m, n.Shader):  # the deciding texture: its chain; in a checker cell: itself
            reasons.extend(_shader_reasons(material.materials if m is reachable[0] else (m,)))
        elif isinstance(m, n.Checker) and (m.even is None or m.odd is None):
            reasons.append(f"{m.loc}: checker without an even or odd texture; those cells show the background")
        elif not isinstance(m, (n.Constant, n.Matte, n.Phong, n.Whitted, n.Checker, n.PolygonMapper)):
            reasons.append(f"{m.loc}: unsupported texture {m.keyword!r}; rendered as a mid-grey matte")
    return "; ".join(dict.fromkeys(reasons)) or None


def _shader_reasons(items: Sequence[n.Material]) -> list[str]:
    """The warnings of the programs that decide the colour (each `.format()`ted), and missing programs."""
    from .bsl import BSLError

    placed = _placed(items, np.eye(4))
    first = len(placed)
    while first > 0 and isinstance(placed[first - 1][0], n.Shader):
        first -= 1
    out: list[str] = []
    for m, _ in placed[first:]:
        if not _readable(m):
            out.append(f"{m.loc}: shader program {m.program!r} not found; rendered as a mid-grey matte")
            continue
        try:
            program = load_shader_program(m)
        except BSLError:
            continue  # bsdf_for raises it: the render stops with the error
        out.extend(w.format() for w in program.warnings)
    return out
