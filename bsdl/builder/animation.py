"""Builders of the animation keywords: `action` (with its modelling function and curves) and the
animation nodes grow, move, shear, turn, tumble, cycle and morph."""

from __future__ import annotations

from typing import Any

from ..errors import BSDLStructureError, BSDLValueError
from ..functions import FUNCTION_NAMES
from ..keywords import KeywordSpec
from ..nodes import Action, Animation, CurveRef, FunctionSpec, InterpolationCurve, Nurbs
from .core import Head, Item, SceneBuilder, _Children, _common, _obj, builds

MODELLING = ("scalefactor", "shearfactor", "direction", "alpha", "morphing", "cycling", "tumblepath")
_FN_OFFSET = {"scalefactor": 1, "shearfactor": 1, "direction": 1, "alpha": 1, "morphing": 1, "cycling": 0,
              "tumblepath": 0}


@builds("action")
def _action(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    fields: dict[str, Any] = {}
    kinds: list[str] = []
    function = FunctionSpec(loc=head.loc)
    for item in state.attrs:
        name = item.value
        if name in MODELLING:
            if kinds and name not in kinds:
                # Quirk Q14: the last function wins but every kind flag stays set.
                b.warn(f"action has several modelling attributes ({', '.join(kinds + [name])}); the last "
                       "function wins", item.loc, BSDLStructureError)
            if name not in kinds:
                kinds.append(name)
            offset = _FN_OFFSET[name]
            fn = item.values[offset:]
            defaults = ("id", 0.0, 1.0, 0.0)
            values = list(fn) + list(defaults[len(fn):])
            function = FunctionSpec(values[0], values[1], values[2], values[3], loc=item.loc)
            if values[0] not in FUNCTION_NAMES:
                # Reported while parsing, as the original did; posing falls back to `id`.
                b.warn_at(f"unknown modelling function {values[0]!r}: id is used", item, BSDLValueError,
                          hint="functions: " + ", ".join(FUNCTION_NAMES))
            if offset:
                fields[name] = item.values[0]
            if name == "tumblepath":
                fields[name] = _curve(b, item)
        elif name in ("center", "axis"):
            fields[name] = item.values[0]
        elif name in ("tumblecenter", "tumbledirection"):
            fields[name] = _curve(b, item)
    times = p[2] if len(p) > 2 else 1.0
    wait = p[3] if len(p) > 3 else 0.0
    node = Action(head.written, head.loc, startframe=p[0], endframe=p[1], times=times, wait=wait, kinds=tuple(kinds),
                    function=function, **fields)
    return Item("action", node, head.written, head.loc)


def _curve(b: SceneBuilder, item: Item) -> CurveRef | None:
    curves = [c.value for c in item.items if isinstance(c.value, (Nurbs, InterpolationCurve))]
    if not curves:
        b.warn(f"{item.keyword} needs one nurbs \"curve\" or interpolationcurve in its block", b.source_map.refine(item.loc, item.keyword),
               BSDLStructureError)
        return None
    curve = curves[-1]
    if isinstance(curve, Nurbs) and curve.kind != "curve":
        b.warn(f'{item.keyword}: nurbs must be of type "curve"', b.source_map.refine(item.loc, item.keyword), BSDLStructureError)
        return None
    return CurveRef(curve)


@builds("grow", "move", "shear", "turn", "tumble", "cycle", "morph")
def _animation(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    objects = tuple(state.objects)
    if spec.name == "morph" and len(objects) > 2:
        for o in objects[2:]:
            b.warn_at("morph takes two objects (FROM and TO); this one is ignored", o, BSDLStructureError)
        objects = objects[:2]
    if not objects:
        b.warn(f"{spec.name} without an object animates nothing", head.where, BSDLStructureError)
    if state.transform_given and spec.name not in ("cycle", "morph"):
        # Quirk Q7: the animation matrix replaces the node's own transform (kept only when off).
        b.warn(f"a transform on {spec.name} is replaced by the animation (wrap the {spec.name} in a list to keep it)",
               head.loc, BSDLStructureError)
    actions = tuple(sorted(state.actions, key=lambda a: a.startframe))  # stable: ties keep input order
    node = Animation(head.written, head.loc, on=state.flag("on", "off", True), actions=actions, items=objects,
                       **_common(state))
    return _obj(head, node)
