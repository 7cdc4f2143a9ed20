"""Per-lane helpers of the whitted integrator and what runs on its hits (BSL programs): gathers
of 3-vectors, device tables, per-lane affine maps, and the ray and hit batches."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np


def take(dr, values: Any, index: Any) -> Any:  # noqa: ANN001 - drjit
    """values[index] of a 3-vector array (drjit gathers only from flat arrays)."""
    # A gather evaluates its source first; one eval of all three components makes that one
    # kernel instead of three, each recomputing what the components share (a program's noise).
    dr.eval(values)
    return type(values)(*(dr.gather(type(c), c, index) for c in (values.x, values.y, values.z)))


def put(dr, target: Any, values: Any, index: Any, active: Any = True) -> None:  # noqa: ANN001 - drjit
    """dr.scatter(target, values, index, active) with the target's components evaluated first, in
    one kernel: each component's scatter evaluates its target, which would otherwise launch the
    scatters queued before it one by one (the values computed again for every component)."""
    dr.eval(target)
    dr.scatter(target, values, index, active)


def upload(kind: Any, values: np.ndarray | None) -> Any:
    """A table as a flat device array of `kind`; an empty scene's tables hold one zero, since a
    gather needs a source even where every lane is masked off."""
    if values is None or not values.size:
        return kind(np.zeros(1, dtype=bool if kind.__name__ == "Bool" else np.float64))
    return kind(np.ascontiguousarray(values).ravel())


class Affine:
    """A 3 x 4 matrix per lane, gathered from a flat table of 12 doubles per entry (or, with
    `first`, the 12 doubles from that per-lane position of a table of records): applied to points
    (with the translation), to vectors (without) and, transposed, to normals."""

    def __init__(self, dr, m, table: Any, index: Any, active: Any = True, first: Any = None) -> None:  # noqa: ANN001
        self.m = m
        start = index * 12 if first is None else first
        self.rows = [dr.gather(m.Float64, table, start + k, active) for k in range(12)]

    def point(self, p: Any) -> Any:
        r = self.rows
        return self.m.Array3f64(*(r[4 * i] * p.x + r[4 * i + 1] * p.y + r[4 * i + 2] * p.z + r[4 * i + 3]
                                  for i in range(3)))

    def vector(self, v: Any) -> Any:
        r = self.rows
        return self.m.Array3f64(*(r[4 * i] * v.x + r[4 * i + 1] * v.y + r[4 * i + 2] * v.z for i in range(3)))

    def transposed(self, n: Any) -> Any:
        """M^T n of the linear part: a normal from the local space of a world-to-local map."""
        r = self.rows
        return self.m.Array3f64(*(r[c] * n.x + r[4 + c] * n.y + r[8 + c] * n.z for c in range(3)))


@dataclass(slots=True)
class Rays:
    """A batch of rays of one recursion level: origins (also the incidence position E of their
    hits), unit directions and BOOGA's ray weight (the product of the kr / kt above, for its 0.05
    limit)."""

    origin: Any  # Array3f64
    direction: Any  # Array3f64
    weight: Any  # Float


@dataclass(slots=True)
class Hits:
    """The hit records of one level (§4): position, normal, incidence position and direction, the
    BOOGA weight of the ray that made each, and the primitive hit (for a program's getnormal)."""

    p: Any
    n: Any
    e: Any
    d: Any
    weight: Any
    prim: Any = None

    def subset(self, dr, index: Any) -> Hits:  # noqa: ANN001 - drjit
        """The hits at `index`."""
        m_uint = type(index)
        dr.eval(self.p, self.n, self.e, self.d, self.weight, self.prim)  # one kernel for every source (see take)
        return Hits(take(dr, self.p, index), take(dr, self.n, index), take(dr, self.e, index),
                    take(dr, self.d, index), dr.gather(type(self.weight), self.weight, index),
                    None if self.prim is None else dr.gather(m_uint, self.prim, index))
