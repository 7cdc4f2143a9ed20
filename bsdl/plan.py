"""A compiled, vectorised pose for scenes with many animated objects (default mode).

The walker (bsdl.pose) poses the scene graph object by object; that costs tens of microseconds
per animated object in Python. A `PosePlan` does the frame-independent work once per scene: over
the shared traversal (bsdl.traverse) it collects items (shapes, material owners, cameras,
lights), each with a chain of static matrices and animation slots, and packs every action into
an `ActionTable`. Posing a frame is then a handful of array operations: ticks for all actions at
once, all action matrices at once, then the chains. Scenes the plan cannot express exactly
(cycle, morph and tumble nodes, default centres of animated children, and --compat booga, which
needs the original's exact scalar rounding) use the walker; `pose` chooses. In the default mode
the walker evaluates move, grow, turn and shear with ActionTables too, so both give the same bits
(tests/bsdl/test_pose_paths.py).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from . import nodes as n
from .actions import ActionTiming
from .functions import EPSILON, FUNCTION_NAMES, ModellingFunction, aft, shape_each
from .traverse import Chain, ChainGroups, Record, traverse

_FN_INDEX = {name: i for i, name in enumerate(FUNCTION_NAMES)}
_KIND_INDEX = {"move": 0, "grow": 1, "turn": 2, "shear": 3}

SlotAction = tuple[int, n.Action, ModellingFunction, ActionTiming, "np.ndarray | None"]
"""(slot, action, its function, its timing, its centre or None for the slot's default centre),
in composition order within each slot."""


class Unplannable(Exception):
    """The scene uses something the plan cannot evaluate exactly; the walker does it."""


def _translations(v: np.ndarray) -> np.ndarray:
    m = np.zeros((len(v), 4, 4))
    m[:, 0, 0] = m[:, 1, 1] = m[:, 2, 2] = m[:, 3, 3] = 1.0
    m[:, :3, 3] = v
    return m


def _about(linear: np.ndarray, c: np.ndarray) -> np.ndarray:
    """T(c) @ L @ T(-c) for batches: the linear map L applied about the centres c."""
    m = linear.copy()
    m[:, :3, 3] = c - np.einsum("nij,nj->ni", linear[:, :3, :3], c)
    return m


def _rotations(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Right-handed rotations (column form) about unit axes; zero axes give identity (Q17 fix)."""
    length = np.sqrt((axis * axis).sum(axis=1))
    zero = length < EPSILON
    nrm = axis * (1 / np.where(zero, 1.0, length))[:, None]
    s, c = np.sin(angle), np.cos(angle)
    t = 1 - c
    n1, n2, n3 = nrm[:, 0], nrm[:, 1], nrm[:, 2]
    m = np.zeros((len(axis), 4, 4))
    m[:, 0, 0] = n1 * n1 + (1 - n1 * n1) * c
    m[:, 1, 0] = n1 * n2 * t + n3 * s
    m[:, 2, 0] = n1 * n3 * t - n2 * s
    m[:, 0, 1] = n1 * n2 * t - n3 * s
    m[:, 1, 1] = n2 * n2 + (1 - n2 * n2) * c
    m[:, 2, 1] = n2 * n3 * t + n1 * s
    m[:, 0, 2] = n1 * n3 * t + n2 * s
    m[:, 1, 2] = n2 * n3 * t - n1 * s
    m[:, 2, 2] = n3 * n3 + (1 - n3 * n3) * c
    m[:, 3, 3] = 1.0
    m[zero] = np.eye(4)
    return m


class ActionTable:
    """The move, grow, turn and shear actions of some animation nodes ("slots"), packed into
    arrays: ticks and matrices of all of them at a frame in a handful of array operations. The
    plan holds one table for a whole scene; the walker one per animation node (the same
    arithmetic, so both give the same bits)."""

    def __init__(self, kinds: Sequence[str], actions: Sequence[SlotAction]) -> None:
        """`kinds`: each slot's keyword; `actions`: see `SlotAction`. An action whose centre is
        None takes the centre given to `matrices` (the walker's default centre at its frame)."""
        a = actions
        count = len(a)
        self.slots = len(kinds)
        self.a_slot = np.array([x[0] for x in a], dtype=np.int64)
        self.a_kind = np.array([_KIND_INDEX[kinds[x[0]]] for x in a], dtype=np.int64)
        self.a_fn = np.array([_FN_INDEX[x[2].name] for x in a], dtype=np.int64)
        self.present = sorted(set(self.a_fn.tolist()))  # the functions used, for shape_each
        self.f_start = np.array([x[2].start for x in a], dtype=float)
        self.f_end = np.array([x[2].end for x in a], dtype=float)
        self.f_step = np.array([x[2].step for x in a], dtype=float)
        self.S = np.array([x[3].startframe for x in a], dtype=float)
        self.E = np.array([x[3].endframe for x in a], dtype=float)
        self.T = np.array([x[3].times for x in a], dtype=float)
        self.W = np.array([x[3].wait for x in a], dtype=float)
        vec = np.zeros((count, 3))
        axis = np.zeros((count, 3))
        center = np.zeros((count, 3))
        alpha = np.zeros(count)
        self.a_default = np.zeros(count, dtype=bool)
        for i, (slot, action, _, _, c) in enumerate(a):
            kind = kinds[slot]
            if kind == "move":
                vec[i] = action.direction
            elif kind == "grow":
                vec[i] = action.scalefactor
            elif kind == "shear":
                vec[i, :2] = action.shearfactor
                axis[i] = action.axis
            else:
                alpha[i] = action.alpha
                axis[i] = action.axis
            if c is not None:
                center[i] = c
            elif kind != "move":
                self.a_default[i] = True
        self.needs_centre = bool(self.a_default.any())
        self.a_vec, self.a_axis, self.a_center, self.a_alpha = vec, axis, center, alpha
        # Position of each action within its slot, for composing in order.
        order = np.zeros(count, dtype=np.int64)
        seen: dict[int, int] = {}
        for i, (slot, *_rest) in enumerate(a):
            order[i] = seen.get(slot, 0)
            seen[slot] = order[i] + 1
        self.a_order = order
        self.max_order = int(order.max()) + 1 if count else 0
        self._shear_rotations()

    def _shear_rotations(self) -> None:
        """Shear's frame-independent rotations R(w, alpha) and R(w, -alpha) (thesis intent, Q3)."""
        sel = self.a_kind == _KIND_INDEX["shear"]
        self.shear_idx = np.nonzero(sel)[0]
        a = self.a_axis[sel]
        w = np.stack([a[:, 1], -a[:, 0], np.zeros(len(a))], axis=1) if len(a) else np.zeros((0, 3))
        wlen = np.sqrt((w * w).sum(axis=1))
        alen = np.sqrt((a * a).sum(axis=1))
        degenerate = wlen < EPSILON
        alpha = np.where(degenerate, np.where(a[:, 2] > 0, 0.0, math.pi) if len(a) else 0.0,
                         np.arccos(np.clip(a[:, 2] / np.where(alen > 0, alen, 1.0), -1.0, 1.0)))
        w = np.where(degenerate[:, None], np.array([1.0, 0.0, 0.0]), w)
        self.shear_to = _rotations(w, alpha)
        self.shear_back = _rotations(w, -alpha)
        # Frame-independent parts of ticks(): which actions repeat, the value F(E) after one run
        # and the gain b = F(E) - F(S) of one run.
        self._repeat = r = np.nonzero(self.T != 1)[0]
        self._after = self._F(r, self.E[r])
        self._gain = self._after - self._F(r, self.S[r])

    def _F(self, sel: np.ndarray | slice, v: np.ndarray) -> np.ndarray:
        """f(AFT(S, E, v)) for the actions `sel` (bsdl.functions, elementwise)."""
        start = self.f_start[sel]
        t = aft(start, self.f_end[sel], self.f_step[sel], self.S[sel], self.E[sel], v)
        return shape_each(self.a_fn[sel], t, start, self.present)

    def ticks(self, frame: float) -> np.ndarray:
        """computeTicks for every action at `frame` (spec 2.3, same operation order)."""
        x = np.full(len(self.S), float(frame))
        out = self._F(slice(None), x)  # T == 1: the function value itself
        r = self._repeat
        if len(r):
            S, E, T, W = self.S[r], self.E[r], self.T[r], self.W[r]
            xs = x[r]
            P = (E - S) + W
            a = (xs - S) / P
            b = self._gain
            k = np.floor(a)
            forward = b * k + self._F(r, S + P * (a - k))
            value = np.where(a <= 1, out[r], forward)  # T >= 2: before S, first run, first pause
            value = np.where(T <= a, b * (T - 1) + self._after, value)
            endless = T == 0
            if endless.any():
                back = endless & (a < 0)
                value = np.where(endless & (a >= 0), forward, value)
                if back.any():
                    rb = r[back]
                    m = np.floor(np.abs(a[back]))
                    value[back] = (-b[back]) * (m + 1) + self._F(rb, S[back] + P[back] * (1 - (np.abs(a[back]) - m)))
            out[r] = value
        return out

    def matrices(self, frame: float, centre: np.ndarray | None = None) -> np.ndarray:
        """The animation matrix of every slot at `frame`; `centre` is the default centre of the
        actions that have none (a table with such actions has one slot: the walker's)."""
        k = self.ticks(frame)
        count = len(k)
        mats = np.empty((count, 4, 4))
        c = self.a_center
        if centre is not None and self.needs_centre:
            c = np.where(self.a_default[:, None], centre, c)
        kinds = self.a_kind
        sel = kinds == 0
        if sel.any():
            mats[sel] = _translations(self.a_vec[sel] * k[sel, None])
        sel = kinds == 1
        if sel.any():
            scale = np.zeros((int(sel.sum()), 4, 4))
            factors = 1 + (self.a_vec[sel] - 1) * k[sel, None]
            scale[:, 0, 0], scale[:, 1, 1], scale[:, 2, 2], scale[:, 3, 3] = factors[:, 0], factors[:, 1], factors[:, 2], 1
            mats[sel] = _about(scale, c[sel])
        sel = kinds == 2
        if sel.any():
            angle = ((self.a_alpha[sel] * k[sel]) * math.pi) / 180
            mats[sel] = _about(_rotations(self.a_axis[sel], angle), c[sel])
        if len(self.shear_idx):
            idx = self.shear_idx
            sh = np.tile(np.eye(4), (len(idx), 1, 1))
            sh[:, 0, 2] = self.a_vec[idx, 0] * k[idx]
            sh[:, 1, 2] = self.a_vec[idx, 1] * k[idx]
            mats[idx] = _about(self.shear_back @ sh @ self.shear_to, c[idx])
        slots = np.tile(np.eye(4), (self.slots, 1, 1))
        for j in range(self.max_order):
            sel = self.a_order == j
            if j == 0:
                slots[self.a_slot[sel]] = mats[sel]  # the first action of each slot
            else:
                slots[self.a_slot[sel]] = mats[sel] @ slots[self.a_slot[sel]]
        return slots


class PosePlan:
    """The frame-independent part of posing one scene (see the module docstring). It is the
    traversal's compile-time strategy: animation nodes become slots, items keep their chains."""

    def __init__(self, scene: n.Scene, poser) -> None:  # noqa: ANN001 - a pose._Poser (static matrices, children, centres)
        self.items: list[Chain] = []
        self.slot_of: dict[int, int] = {}
        self.slot_nodes: list[n.Animation] = []
        self._actions: list[SlotAction] = []
        self.poser = poser
        self.records: list[Record] = traverse(scene.objects, self)
        self.table = ActionTable([node.keyword for node in self.slot_nodes], self._actions)
        self.chains = ChainGroups(self.items)

    # The traversal's questions, answered at compile time.

    def children(self, node: n.Object) -> tuple[n.Object, ...]:
        """As the walker (cycle and morph nodes that are on never get here: they are unplannable)."""
        return self.poser.children(node)

    def local(self, node: n.Object) -> np.ndarray:
        """The node's static matrix, as the walker has it."""
        return self.poser.local(node)

    def item(self, chain: Chain) -> int:
        """Keep the item's chain (its static products and slot numbers) for `worlds`."""
        self.items.append(chain)
        return len(self.items) - 1

    def materials(self, node: n.Object) -> tuple[n.Material, ...]:
        """As the walker (in the default mode, the only one a plan poses)."""
        return self.poser.materials(node)

    def animation(self, node: n.Animation) -> int:
        """The node's slot number; Unplannable for cycle, morph and tumble, and for a default
        centre that moves with an animated child."""
        key = id(node)
        slot = self.slot_of.get(key)
        if slot is not None:
            return slot
        if node.keyword not in _KIND_INDEX:
            raise Unplannable(node.keyword)
        ordered, warnings = self.poser.fixed_slot_actions(node)
        for w in warnings:
            self.poser.warn(w)
        if ordered is None:
            raise Unplannable("default centre of an animated child")
        slot = self.slot_of[key] = len(self.slot_nodes)
        self.slot_nodes.append(node)
        self._actions.extend((slot, *a) for a in ordered)
        return slot

    # Evaluate.

    def worlds(self, frame: float) -> np.ndarray:
        """World matrices of all items at `frame`."""
        return self.chains.worlds(self.table.matrices(frame) if self.slot_nodes else np.zeros((0, 4, 4)))
