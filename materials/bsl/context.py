"""The shading context's variables (bsl-reference.md §7): how each is read and assigned; the
derived ones (object and texture positions and normals) go through the host's transforms."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from .expr import State
from .values import REAL, VECTOR

CONTEXT_KINDS = {"Col": VECTOR, "WPos": VECTOR, "WNorm": VECTOR, "OPos": VECTOR, "ONorm": VECTOR, "TPos": VECTOR,
                 "TNorm": VECTOR, "Eye": VECTOR, "RDir": VECTOR, "Illum": VECTOR, "LDir": VECTOR, "LDist": REAL}

# The State.vars entries an assignment to a context variable changes (see context_writer): the derived
# variables are stored through WPos / WNorm, Eye also recomputes RDir, RDir is read-only. Branches and
# loops merge exactly these (a derived name has no entry of its own).
STORED_BY = {"OPos": ("WPos",), "TPos": ("WPos",), "TNorm": ("WPos",), "ONorm": ("WNorm",), "Eye": ("Eye", "RDir"),
             "RDir": ()}


def context_reader(name: str) -> Callable[[State], Any]:
    """How a context variable is read: the stored ones directly, the derived ones (§7.2) from
    the world position and normal through the host's transforms."""
    if name in ("Col", "WPos", "WNorm", "Eye", "RDir", "Illum", "LDir", "LDist"):
        return lambda st: st.vars[name]
    if name == "OPos":
        return lambda st: st.host.to_object(st.ops.arr_vec(st.vars["WPos"]))
    if name == "TPos":
        return lambda st: st.host.to_texture(st.host.to_object(st.ops.arr_vec(st.vars["WPos"])))
    if name == "ONorm":
        return lambda st: _object_normal(st)
    if name == "TNorm":
        def texture_normal(st: State) -> Any:
            onorm = _object_normal(st)
            mapped = st.ops.normalize(st.host.normal_to_texture(onorm))
            return st.ops.select(st.host.texture_transformed, mapped, onorm, VECTOR)
        return texture_normal
    raise AssertionError(name)


def _object_normal(st: State) -> Any:
    wnorm = st.ops.arr_vec(st.vars["WNorm"])
    mapped = st.ops.normalize(st.host.normal_to_object(wnorm))
    return st.ops.select(st.host.object_transformed, mapped, wnorm, VECTOR)


def context_writer(name: str) -> Callable[[State, Any], None]:
    def set_(key: str) -> Callable[[State, Any], None]:
        def write(st: State, value: Any) -> None:
            st.vars[key] = value  # branches and loops merge by their masks afterwards
        return write

    if name == "Col":
        plain = set_("Col")
        return lambda st, v: plain(st, st.ops.f32_vec(v))  # stored as 3 floats
    if name in ("WPos", "WNorm", "Illum", "LDir", "LDist"):
        return set_(name)
    if name == "Eye":
        eye, rdir = set_("Eye"), set_("RDir")

        def write_eye(st: State, value: Any) -> None:
            eye(st, value)
            rdir(st, st.ops.normalize(st.ops.vmap2(st.vars["WPos"], value, st.ops.sub)))
        return write_eye
    if name == "RDir":
        return lambda st, v: None  # read-only: the original ignores the assignment
    wpos = set_("WPos")
    if name == "OPos":
        return lambda st, v: wpos(st, st.host.from_object(st.ops.arr_vec(v)))
    if name == "TPos":
        return lambda st, v: wpos(st, st.host.from_object(st.host.from_texture(st.ops.arr_vec(v))))
    if name == "ONorm":
        wnorm = set_("WNorm")

        def write_onorm(st: State, value: Any) -> None:
            value = st.ops.arr_vec(value)
            mapped = st.ops.normalize(st.host.normal_from_object(value))
            wnorm(st, st.ops.select(st.host.object_transformed, mapped, value, VECTOR))
        return write_onorm
    if name == "TNorm":
        # The original's bug (§7.1): the mapped normal lands in OPos; WNorm is recomputed from an
        # unchanged ONorm, i.e. stays as it is.
        return lambda st, v: wpos(st, st.host.from_object(st.host.normal_from_texture(st.ops.arr_vec(v))))
    raise AssertionError(name)
