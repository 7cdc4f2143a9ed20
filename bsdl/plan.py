"""A compiled, vectorised pose for scenes with many animated objects (default mode).

`pose.pose` walks the scene graph object by object; that costs tens of microseconds per
animated object in Python. A `PosePlan` does the frame-independent work once per scene: it
flattens the graph into items (shapes, material owners, cameras, lights), each with a chain of
static matrices and animation slots, and packs every action into numpy arrays. Posing a frame
is then a handful of array operations: ticks for all actions at once, all action matrices at
once, then the chains. Scenes the plan cannot express exactly (cycle, morph and tumble nodes,
default centres of animated children, and --compat booga, which needs the original's exact
scalar rounding) use the walker; `pose` chooses, and tests check that both give the same frames.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import nodes as n
from .functions import EPSILON, FUNCTION_NAMES

_FN_INDEX = {name: i for i, name in enumerate(FUNCTION_NAMES)}
_KIND_INDEX = {"move": 0, "grow": 1, "turn": 2, "shear": 3}


class Unplannable(Exception):
    """The scene uses something the plan cannot evaluate exactly; the walker does it."""


@dataclass(slots=True)
class _Item:
    chain_static: list[np.ndarray]  # S0, S1, ... (one more than slots)
    chain_slots: list[int]


def _vec_aft(start, end, step, S, E, x):  # noqa: ANN001, ANN202 - arrays in, array out
    t_inside = start + ((x - S) / (E - S)) * (end - start)
    stepped = step - EPSILON > 0
    safe_step = np.where(stepped, step, 1.0)
    t_inside = np.where(stepped, safe_step * np.floor(t_inside / safe_step + EPSILON), t_inside)
    inside = (x < E - EPSILON) & (start < end)
    return np.where(x <= S + EPSILON, start, np.where(inside, t_inside, end))


def _vec_shape(fn, t, start):  # noqa: ANN001, ANN202
    """The ten modelling functions for arrays (same operation order as bsdl.functions)."""
    out = np.empty_like(t)
    names = FUNCTION_NAMES
    for i, name in enumerate(names):
        sel = fn == i
        if not sel.any():
            continue
        ts = t[sel]
        if name == "const":
            v = start[sel]
        elif name == "id":
            v = ts
        elif name == "pulse":
            v = np.where((ts < 0.25 - EPSILON) | (ts >= 0.75 - EPSILON), 0.0, 1.0)
        elif name == "quad":
            v = 4 * ts * ts - 4 * ts + 1
        elif name == "saw":
            v = np.where(ts + EPSILON >= 1, 0.0, ts)
        elif name == "smoothstep":
            v = ts * ts * (3 - 2 * ts)
        elif name == "sqrt":
            v = np.sqrt(np.abs(ts * 2 - 1))
        elif name == "step":
            v = np.where(ts < 0.5 - EPSILON, 0.0, 1.0)
        elif name == "triangle":
            v = np.where(ts < 0.5, 2 * ts, 2 - 2 * ts)
        elif name == "sin":
            v = np.sin(ts * math.pi * 20)
        else:  # pragma: no cover - FUNCTION_NAMES and this list are kept in step by tests
            raise AssertionError(name)
        out[sel] = v
    return out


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


class PosePlan:
    """The frame-independent part of posing one scene (see the module docstring)."""

    def __init__(self, scene: n.Scene, poser) -> None:  # noqa: ANN001 - a pose._Poser
        self.items: list[_Item] = []
        self.slot_of: dict[int, int] = {}
        self.slot_nodes: list[n.Animation] = []
        self._actions: list[tuple[int, n.Action, object, object]] = []
        self.poser = poser
        self.records = self._walk(scene)
        self._pack_actions()
        self._pack_items()

    # Compile: the same traversal as pose.pose, with animation nodes left symbolic.

    def _slot(self, node: n.Animation) -> int:
        key = id(node)
        slot = self.slot_of.get(key)
        if slot is not None:
            return slot
        if node.keyword not in _KIND_INDEX:
            raise Unplannable(node.keyword)
        slot = self.slot_of[key] = len(self.slot_nodes)
        self.slot_nodes.append(node)
        center = None
        poser = self.poser
        ordered = []
        for action in node.actions:
            if not poser._matching(node, action):
                continue
            fn, timing = poser._timing(action)
            if node.keyword in ("grow", "turn", "shear") and action.center is None:
                if center is None:
                    if not all(poser.is_static(c) for c in poser.children(node)):
                        raise Unplannable("default centre of an animated child")
                    center = poser.center_of(node)
            ordered.append((timing.startframe, action, fn, timing, center if action.center is None else
                            np.array(action.center)))
            # Frame-independent warnings the walker's per-kind functions would give.
            axis_zero = action.axis is not None and math.sqrt(sum(x * x for x in action.axis)) < EPSILON
            if node.keyword == "turn" and axis_zero:
                poser.warn(f"{action.loc}: rotation: zero axis, no rotation")
            elif node.keyword == "shear" and axis_zero:
                poser.warn(f"{action.loc}: shear: zero axis, using the -z normal as BOOGA does")
        ordered.sort(key=lambda a: a[0])  # stable: ties keep input order, as compose_actions
        for _, action, fn, timing, c in ordered:
            self._actions.append((slot, action, fn, timing, c))
        return slot

    def _walk(self, scene: n.Scene) -> list[tuple]:
        """Returns records in pose order: ("shape", node, path, item, material), ("camera", node,
        item), ("light", node, item); material = (materials, owner item) or None."""
        poser = self.poser
        records: list[tuple] = []
        camera_found = False
        stack = [(obj, [np.eye(4)], [], None, "") for obj in reversed(scene.objects)]
        while stack:
            node, statics, slots, material, path = stack.pop()
            if isinstance(node, n.Animation) and node.on:
                slot = self._slot(node)
                statics, slots = statics + [np.eye(4)], slots + [slot]
            else:
                statics = statics[:-1] + [statics[-1] @ poser.local(node)]
            here = f"{path}/{node.keyword}" if path else node.keyword

            def item(statics: list = statics, slots: list = slots) -> int:
                self.items.append(_Item(statics, slots))
                return len(self.items) - 1

            if node.materials:
                material = (node.materials, item())
            if isinstance(node, n.Primitive):
                if not isinstance(node, n.NullObject):
                    records.append(("shape", node, here, item(), material))
                continue
            if isinstance(node, n.Camera):
                if not camera_found and node.on:
                    camera_found = True
                    records.append(("camera", node, item()))
                continue
            if isinstance(node, n.Light) and node.on:
                records.append(("light", node, item()))
            if isinstance(node, n.BuildingPart):
                records.append(("unsupported", "building system"))
                continue
            if isinstance(node, n.MultiObject):
                if node.child is not None:
                    from .pose import replica_shifts

                    for i, shift in reversed(replica_shifts(node)):
                        stack.append((node.child, statics[:-1] + [statics[-1] @ shift], slots, material, f"{here}#{i}"))
                continue
            for child in reversed(poser.children(node)):
                stack.append((child, statics, slots, material, here))
        return records

    def _pack_actions(self) -> None:
        a = self._actions
        count = len(a)
        self.a_slot = np.array([x[0] for x in a], dtype=np.int64)
        self.a_kind = np.array([_KIND_INDEX[self.slot_nodes[x[0]].keyword] for x in a], dtype=np.int64)
        self.a_fn = np.array([_FN_INDEX[x[2].name] for x in a], dtype=np.int64)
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
        for i, (slot, action, _, _, c) in enumerate(a):
            kind = self.slot_nodes[slot].keyword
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

    def _pack_items(self) -> None:
        """Group items by animation depth; each level multiplies one slot and one static."""
        self.static_items = []
        self.levels: dict[int, tuple[np.ndarray, list[np.ndarray], list[np.ndarray]]] = {}
        by_depth: dict[int, list[int]] = {}
        for i, it in enumerate(self.items):
            by_depth.setdefault(len(it.chain_slots), []).append(i)
        for depth, idx in by_depth.items():
            statics = [np.stack([self.items[i].chain_static[j] for i in idx]) for j in range(depth + 1)]
            # None marks a level whose static matrices are all the identity (no multiply needed).
            statics = [None if np.array_equal(st, np.broadcast_to(np.eye(4), st.shape)) else st for st in statics]
            slots = [np.array([self.items[i].chain_slots[j] for i in idx], dtype=np.int64) for j in range(depth)]
            self.levels[depth] = (np.array(idx, dtype=np.int64), statics, slots)

    # Evaluate.

    def _F(self, sel: np.ndarray | slice, v: np.ndarray) -> np.ndarray:
        """f(AFT(S, E, v)) for the actions `sel`."""
        return _vec_shape(self.a_fn[sel], _vec_aft(self.f_start[sel], self.f_end[sel], self.f_step[sel],
                                                   self.S[sel], self.E[sel], v), self.f_start[sel])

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

    def node_matrices(self, frame: float) -> np.ndarray:
        """The animation matrix of every slot at `frame`."""
        k = self.ticks(frame)
        count = len(k)
        mats = np.empty((count, 4, 4))
        c = self.a_center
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
        slots = np.tile(np.eye(4), (len(self.slot_nodes), 1, 1))
        for j in range(self.max_order):
            sel = self.a_order == j
            if j == 0:
                slots[self.a_slot[sel]] = mats[sel]  # the first action of each slot
            else:
                slots[self.a_slot[sel]] = mats[sel] @ slots[self.a_slot[sel]]
        return slots

    def worlds(self, frame: float) -> np.ndarray:
        """World matrices of all items at `frame`."""
        slots = self.node_matrices(frame) if self.slot_nodes else np.zeros((0, 4, 4))
        out = np.empty((len(self.items), 4, 4))
        for depth, (idx, statics, slot_idx) in self.levels.items():
            w = statics[0] if statics[0] is not None else np.broadcast_to(np.eye(4), (len(idx), 4, 4))
            for j in range(depth):
                w = slots[slot_idx[j]] if j == 0 and statics[0] is None else w @ slots[slot_idx[j]]
                if statics[j + 1] is not None:
                    w = w @ statics[j + 1]
            out[idx] = w
        return out
