"""The one traversal of the scene graph behind a pose, shared by the walker and the plan.

`traverse` visits the objects in document pre-order, once per instance of a define, and returns
the records a posed scene is made of: shapes, the first camera that is on, lights that are on,
point lights that are off (the original still draws their spheres) and nodes that are parsed but
not rendered. Every record that needs a world matrix names an *item*; an object whose textures
colour the shapes below it is an item too (textures are evaluated in its coordinates). Items are
numbered in the order they are met, so the walker (bsdl.pose, one frame) and the plan
(bsdl.plan, compiled once for every frame) number them alike, and a posed scene's content
(records + the items' world matrices) is the same whichever of them computed it.

What is frame- or mode-dependent is asked of a `Strategy`: which children a node shows (cycle,
morph, level of detail), a node's static matrix, the slot (a numbered animation matrix) an
animation node contributes, and the textures an object carries (--compat booga drops the own
transforms of textures used through `define`, as the original's copies did). The walker has
evaluated a slot's matrix at its frame; the plan evaluates its slots for each frame later. Along
a path the traversal keeps a `Chain`, world = S0 @ A0 @ S1 @ A1 @ ... @ Sk, where the S are
products of static matrices and the A slots; `ChainGroups` multiplies the chains out for both,
so their matrices agree bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from . import nodes as n
from .errors import BSDLLimitError

# Deepest chain of objects (nesting plus definitions used inside definitions) a pose will walk.
MAX_DEPTH = 400
# A scene whose definitions multiply out to more shapes than this is refused, not expanded.
MAX_SHAPES = 5_000_000

Material = tuple[tuple[n.Material, ...], int]
"""The textures on a shape's path (deepest wins) and the item of the object they are attached to."""

Record = tuple
"""("shape", node, path, item, Material | None), ("camera", node, item), ("light", node, item) for
a light that is on, ("off_light", node, item) for a point light that is off, or ("unsupported",
what): plain tuples, as a large scene has hundreds of thousands of them."""


@dataclass(frozen=True, slots=True)
class Chain:
    """The matrices from the root to a node: world = S0 @ A0 @ S1 @ ... @ A(k-1) @ Sk, with the
    static products S in `statics` and the slot numbers of the animation matrices A in
    `animations`."""

    statics: tuple[np.ndarray, ...]
    animations: tuple[int, ...] = ()

    def then(self, m: np.ndarray) -> Chain:
        """The chain with a static matrix acting after (inside) what it holds."""
        return Chain(self.statics[:-1] + (self.statics[-1] @ m,), self.animations)

    def animated(self, slot: int) -> Chain:
        """The chain with an animation matrix (its slot), then an empty static product."""
        return Chain(self.statics + (np.eye(4),), self.animations + (slot,))


class Strategy(Protocol):
    """What the traversal asks about the nodes it visits."""

    def children(self, node: n.Object) -> tuple[n.Object, ...]:
        """The children shown (cycle: one of them; morph: the blend; level of detail: the first)."""

    def local(self, node: n.Object) -> np.ndarray:
        """The node's own static 4x4 matrix."""

    def animation(self, node: n.Animation) -> int | None:
        """The slot of an animation node that is on (the same for every instance of it), or None
        where its own transform stays (cycle and morph never set one)."""

    def item(self, chain: Chain) -> int:
        """Register an item whose world matrix is `chain` multiplied out; its number."""

    def materials(self, node: n.Object) -> tuple[n.Material, ...]:
        """The textures the node carries in this mode (non-empty where `node.materials` is)."""


def traverse(objects: tuple[n.Object, ...], strategy: Strategy) -> list[Record]:
    """The records of a pose (see `Record`), in document pre-order."""
    records: list[Record] = []
    camera_found = False
    shapes = 0
    root = Chain((np.eye(4),))
    # Explicit stack: (node, chain to its parent, inherited material, path, depth).
    stack: list[tuple[n.Object, Chain, Material | None, str, int]] = [
        (obj, root, None, "", 0) for obj in reversed(objects)
    ]
    while stack:
        node, chain, material, path, depth = stack.pop()
        if depth > MAX_DEPTH:
            raise BSDLLimitError(f"scene nests deeper than {MAX_DEPTH} levels", node.loc)
        slot = strategy.animation(node) if isinstance(node, n.Animation) and node.on else None
        chain = chain.then(strategy.local(node)) if slot is None else chain.animated(slot)
        here = f"{path}/{node.keyword}" if path else node.keyword
        if node.materials:
            material = (strategy.materials(node), strategy.item(chain))
        if isinstance(node, n.Primitive):  # a nullobject too: the original lists it (it draws nothing)
            records.append(("shape", node, here, strategy.item(chain), material))
            shapes += 1
            if shapes > MAX_SHAPES:
                raise BSDLLimitError(f"the scene expands to more than {MAX_SHAPES} shapes", node.loc)
            continue
        if isinstance(node, n.Camera):
            if not camera_found and node.on:
                camera_found = True
                records.append(("camera", node, strategy.item(chain)))
            continue
        if isinstance(node, n.Light):
            if node.on:
                records.append(("light", node, strategy.item(chain)))
            elif isinstance(node, n.PointLight):
                # It lights nothing, but the original still draws its sphere, which blocks the
                # other lights' shadow rays (booga-shading.md §6.2).
                records.append(("off_light", node, strategy.item(chain)))
        if isinstance(node, n.BuildingPart):
            records.append(("unsupported", "building system"))
            continue
        if isinstance(node, n.MultiObject):
            if node.child is not None:
                for i, shift in reversed(replica_shifts(node)):
                    stack.append((node.child, chain.then(shift), material, f"{here}#{i}", depth + 1))
            continue
        for child in reversed(strategy.children(node)):
            stack.append((child, chain, material, here, depth + 1))
    return records


class ChainGroups:
    """Items' chains whose animation values are slot numbers, grouped by animation depth, to be
    multiplied out for all items at once: per level one array product with the slots' matrices
    and one with the statics. The plan packs its items once for every frame; the walker its own
    at its frame. Both thus multiply in the same order and skip the same identity levels (which
    keeps even the sign of a zero alike)."""

    def __init__(self, items: list[Chain]) -> None:
        self.count = len(items)
        self.levels: dict[int, tuple[np.ndarray, list[np.ndarray | None], list[np.ndarray]]] = {}
        by_depth: dict[int, list[int]] = {}
        for i, it in enumerate(items):
            by_depth.setdefault(len(it.animations), []).append(i)
        for depth, idx in by_depth.items():
            statics = [np.stack([items[i].statics[j] for i in idx]) for j in range(depth + 1)]
            # None marks a level whose static matrices are all the identity (no multiply needed).
            statics = [None if np.array_equal(st, np.broadcast_to(np.eye(4), st.shape)) else st for st in statics]
            slots = [np.array([items[i].animations[j] for i in idx], dtype=np.int64) for j in range(depth)]
            self.levels[depth] = (np.array(idx, dtype=np.int64), statics, slots)

    def worlds(self, slots: np.ndarray) -> np.ndarray:
        """Every item's world matrix S0 @ A0 @ S1 @ ... left to right, A the `slots` matrices."""
        out = np.empty((self.count, 4, 4))
        for depth, (idx, statics, slot_idx) in self.levels.items():
            w = statics[0] if statics[0] is not None else np.broadcast_to(np.eye(4), (len(idx), 4, 4))
            for j in range(depth):
                w = slots[slot_idx[j]] if j == 0 and statics[0] is None else w @ slots[slot_idx[j]]
                if statics[j + 1] is not None:
                    w = w @ statics[j + 1]
            out[idx] = w
        return out


def unsupported_warnings(records: list[Record]) -> list[str]:
    """One warning per kind of node that is parsed but not rendered, with its count."""
    counts: dict[str, int] = {}
    for r in records:
        if r[0] == "unsupported":
            counts[r[1]] = counts.get(r[1], 0) + 1
    return [f"{count} {what} node(s) are parsed but not turned into geometry yet; they are not rendered"
            for what, count in counts.items()]


def replica_shifts(node: n.MultiObject) -> list[tuple[int, np.ndarray]]:
    """(index, 4x4 shift) of each copy of a multiobject's child, in document order. Copies are
    shifted in the multiobject's own space, after the child's own transform."""
    shifts = []
    for i, offset in enumerate(replica_offsets(node.replicas)):
        shift = np.eye(4)
        shift[:3, 3] = offset
        shifts.append((i, shift))
    return shifts


def replica_offsets(replicas: tuple[tuple[int, n.Vec3], ...]) -> list[np.ndarray]:
    """The offset of each copy of a multiobject's child, in document order."""
    offsets = [np.zeros(3)]
    for count, d in replicas:
        step = np.array(d)
        offsets = [o + i * step for i in range(count) for o in offsets]
    return offsets
