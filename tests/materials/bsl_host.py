"""A configurable test host for BSL programs (materials.bsl.compiler.Host) and helpers that write a
program into a folder, compile it and run it over a batch of points with the drjit llvm backend.

Import this before drjit: `backend.activate` must choose the variant before drjit is imported."""

from __future__ import annotations

import itertools
import os
from collections.abc import Sequence
from typing import Any

import numpy as np

from renderfarm.scene import backend

mi = backend.activate(backend.choose("auto"))

import drjit as dr  # noqa: E402 - after backend.activate

from materials.bsl import load_program  # noqa: E402

m = dr.llvm.ad

_names = itertools.count()


class TestHost:
    """The shading context of a batch: point lights, an ambient sum, a translated object (offset)
    around `centre`, a `trace` that returns `trace_colour` on active lanes (or the incoming colour
    where `trace_colour` is None: a miss), per-lane `random` values, a shadow test that blocks the
    lights listed in `blocked` (by index), and `texel` through materials.bsl.images.bsl_texel."""

    __test__ = False  # not a pytest class

    def __init__(self, lights: Sequence = (), offset=(0.0, 0.0, 0.0), centre=(0.0, 0.0, 0.0), ambient=(0.0, 0.0, 0.0),
                 trace_colour=None, random: Sequence[float] | None = None, blocked: Sequence[int] = ()) -> None:
        self.m = m
        self.lights = [(m.Array3f64(*p), m.Array3f(*i), m.Float64(r)) for p, i, r in lights]
        self.ambient = m.Array3f(*ambient)
        self.offset = m.Array3f64(*offset)
        self.c = m.Array3f64(*centre)
        self.object_transformed = any(offset)
        self.texture_transformed = False
        self.trace_colour = trace_colour
        self.random_values = random
        self.blocked = {id(self.lights[i][0]) for i in blocked}
        self.traced: list = []  # (origin, direction, col, active) of each trace call
        self.visible_calls = 0
        self.random_sites: list[int] = []

    def to_object(self, p: Any) -> Any:
        return p - self.offset

    def from_object(self, p: Any) -> Any:
        return p + self.offset

    def normal_to_object(self, n: Any) -> Any:
        return n

    def normal_from_object(self, n: Any) -> Any:
        return n

    def to_texture(self, p: Any) -> Any:
        return p

    def from_texture(self, p: Any) -> Any:
        return p

    def normal_to_texture(self, n: Any) -> Any:
        return n

    def normal_from_texture(self, n: Any) -> Any:
        return n

    def centre(self) -> Any:
        return self.c

    def getnormal(self, p: Any, active: Any) -> Any:
        return dr.normalize(p - self.c)

    def visible(self, p: Any, position: Any, radius: Any, active: Any) -> Any:
        self.visible_calls += 1
        return m.Bool(id(position) not in self.blocked)

    def trace(self, o: Any, d: Any, col: Any, active: Any) -> Any:
        self.traced.append((o, d, col, active))
        if self.trace_colour is None:
            return col
        hit = m.Array3f64(*self.trace_colour)
        if active is True:
            return hit + 0.0 * col
        return dr.select(active, hit, col)

    def random(self, site: int) -> Any:
        self.random_sites.append(site)
        if self.random_values is None:
            return m.Float64(0.5)
        return m.Float64(np.asarray(self.random_values, dtype=np.float64))

    def texel(self, image: Any, x: Any, y: Any) -> Any:
        from materials.bsl.images import bsl_texel

        texels = m.Float(np.ascontiguousarray(image.pixels, dtype=np.float32).ravel())
        return bsl_texel(m, texels, 0, image.width, image.height, x, y)


def vec3(points: Any) -> Any:
    """An (N, 3) array (or one 3-tuple) as m.Array3f64."""
    a = np.atleast_2d(np.asarray(points, dtype=np.float64))
    return m.Array3f64(*(m.Float64(np.ascontiguousarray(a[:, i])) for i in range(3)))


def write(folder: Any, source: str, name: str | None = None) -> str:
    """`source` as a new .bsl file in `folder` (a fresh name each time: load_program caches by file)."""
    path = os.path.join(str(folder), name or f"p{next(_names)}.bsl")
    with open(path, "w", encoding="latin-1") as f:
        f.write(source)
    return path


def program(folder: Any, source: str, arguments: Sequence = (), **kwargs: Any) -> Any:
    return load_program(write(folder, source), arguments, **kwargs)


def run(prog: Any, host: TestHost | None = None, wpos: Any = ((0.0, 0.0, 1.0),), wnorm: Any = None,
        eye: Any = (0.0, 0.0, 5.0), col: Any = (0.9, 0.9, 0.9), rdir: Any = None) -> np.ndarray:
    """The program's colour at the points `wpos` ((N, 3)) as a (N, 3) float32 array. The normal
    defaults to the unit vector from the origin, the ray direction to normalize(wpos - eye)."""
    host = host or TestHost()
    p = np.atleast_2d(np.asarray(wpos, dtype=np.float64))
    n = len(p)
    if wnorm is None:
        lengths = np.linalg.norm(p, axis=1, keepdims=True)
        wnorm = np.where(lengths > 0, p / np.where(lengths > 0, lengths, 1), [0.0, 0.0, 1.0])
    e = np.broadcast_to(np.asarray(eye, dtype=np.float64), (n, 3))
    if rdir is None:
        d = p - e
        rdir = d / np.linalg.norm(d, axis=1, keepdims=True)
    c = np.broadcast_to(np.asarray(col, dtype=np.float64), (n, 3))
    out = prog.run(host, m.Array3f(*(m.Float(np.ascontiguousarray(c[:, i], dtype=np.float32)) for i in range(3))),
                   vec3(p), vec3(np.broadcast_to(wnorm, (n, 3))), vec3(e), vec3(np.broadcast_to(rdir, (n, 3))))
    return np.array(out, dtype=np.float32).reshape(3, -1).T


def colour(folder: Any, source: str, arguments: Sequence = (), host: TestHost | None = None, **kwargs: Any
           ) -> np.ndarray:
    """Compile `source` and run it (see `run`)."""
    return run(program(folder, source, arguments), host, **kwargs)
