"""BSL -> drjit: a program becomes a tree of Python closures that, run over a batch of shading
points, records one vectorised drjit computation for all of them (bsl-reference.md §14).

Compilation is an abstract interpretation of the syntax tree: every expression's type is known
statically (materials.bsl.values), constants are folded and propagated through variables (the
parameters bound from the scene are constants, so `if (justclouds == 1)` leaves one branch),
and names are resolved like the original's parser resolves them, with its warnings for unknown
names and functions. At run time each point is a lane: `if` runs both branches under masks and
merges what they assigned with selects; `while`/`for` iterate until no lane's condition holds
(with an iteration limit: a loop that never ends is an error, not a hang).

Where the original depends on the order in which points are shaded, this follows the
reference's §6.8 for a parallel implementation: parameters and nested programs' arguments are
bound at load time (an argument that differs from point to point is bound per point), every
point starts with Illum = LDir = [0,0,0] and LDist = 0, recursion through `trace` gets its own
variables, `rand()` draws from a per-point stream, and an assignment's right side is evaluated
once (§7.3's double evaluation only shows in side effects)."""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

from bsdl.errors import BSDLWarning, Loc

from . import tree as t
from .builtins import BUILTINS
from .context import CONTEXT_KINDS, STORED_BY, context_reader, context_writer
from .errors import BSLError, BSLLimitError, BSLNameError, BSLTypeError, used_by
from .expr import _NOT_CONST, E, Known, State, _const
from .values import EPSILON, REAL, STRING, VECTOR, Ops, is_const, numeric_string, to_string, type_name

MAX_LOOP_ITERATIONS = 10_000  # per loop and shading batch; a loop still running after this is an error
MAX_NESTED_PROGRAMS = 16  # shader() statements within shader() statements

DECLARED_KINDS = {"real": REAL, "color": VECTOR, "vector": VECTOR, "string": STRING}
ZERO = {REAL: 0.0, VECTOR: (0.0, 0.0, 0.0), STRING: " "}  # declared defaults (§4.1): a string of one blank
OTHER = "other"  # a value from the scene BSL cannot operate on (a 2-vector, a matrix)


class Host(Protocol):
    """What a renderer gives a program about the shading points of a batch (one lane each).
    Points, vectors and normals are m.Array3f64; `active` masks the lanes that need an answer."""

    m: Any  # the drjit namespace: drjit.llvm.ad or drjit.cuda.ad
    lights: list  # point lights that are on: (position Array3f64, intensity Array3f, radius Float64)
    ambient: Any  # Array3f: the sum of the ambient lights' colour x luminance
    object_transformed: Any  # Bool per lane (or bool): the textured object has a transform
    texture_transformed: Any  # the same for the texture's own transforms

    def to_object(self, p: Any) -> Any: ...
    def from_object(self, p: Any) -> Any: ...
    def normal_to_object(self, n: Any) -> Any: ...  # not normalised
    def normal_from_object(self, n: Any) -> Any: ...
    def to_texture(self, p: Any) -> Any: ...  # object -> texture coordinates
    def from_texture(self, p: Any) -> Any: ...
    def normal_to_texture(self, n: Any) -> Any: ...
    def normal_from_texture(self, n: Any) -> Any: ...
    def centre(self) -> Any: ...  # the textured object's bounding-box centre, object coordinates
    def getnormal(self, p: Any, active: Any) -> Any: ...  # the primitive's normal at p (object coordinates)
    def visible(self, p: Any, position: Any, radius: Any, active: Any) -> Any: ...  # the shadow test
    def trace(self, origin: Any, direction: Any, col: Any, active: Any) -> Any: ...  # the colour seen
    def random(self, site: int) -> Any: ...  # Float64 in [0, 1), per point and call site
    def texel(self, image: Any, x: Any, y: Any) -> Any: ...  # §9.7 sampling of a loaded image


class MapTransforms:
    """Host's eight transforms (§7.2) from the four maps a host keeps in `_maps`: world -> object,
    object -> world, object -> texture, texture -> object, each with `point(p)` (the affine map of
    a point) and `transposed(n)` (the transpose of its linear part applied to n). A normal goes by
    the inverse transpose of the points' map, which is the transpose of the opposite map."""

    _maps: list

    def to_object(self, p: Any) -> Any:
        return self._maps[0].point(p)

    def from_object(self, p: Any) -> Any:
        return self._maps[1].point(p)

    def normal_to_object(self, n: Any) -> Any:
        return self._maps[1].transposed(n)

    def normal_from_object(self, n: Any) -> Any:
        return self._maps[0].transposed(n)

    def to_texture(self, p: Any) -> Any:
        return self._maps[2].point(p)

    def from_texture(self, p: Any) -> Any:
        return self._maps[3].point(p)

    def normal_to_texture(self, n: Any) -> Any:
        return self._maps[3].transposed(n)

    def normal_from_texture(self, n: Any) -> Any:
        return self._maps[2].transposed(n)


@dataclass(slots=True)
class Slot:
    """A variable: its name and declared kind (parameters and declarations; one per declarator)."""

    name: str
    declared: str
    id: int = field(default_factory=itertools.count().__next__)

    def __hash__(self) -> int:
        return self.id


class Scope:
    def __init__(self, parent: Scope | None) -> None:
        self.parent, self.names = parent, {}

    def find(self, name: str) -> Slot | None:
        scope: Scope | None = self
        while scope is not None:
            if name in scope.names:
                return scope.names[name]
            scope = scope.parent
        return None


Loader = Callable[[str, str], "t.ProgramTree | None"]  # (file name as written, caller's file) -> tree


@dataclass(frozen=True, eq=False)
class Image:
    """An image texturemap reads: float32 RGB, bottom row first (§9.7: row 0 is the bottom)."""

    name: str
    pixels: Any  # numpy (height, width, 3) float32
    width: int
    height: int


ImageLoader = Callable[[str, str], "Image | None"]  # (name as written, caller's file) -> image


@dataclass
class Compiled:
    """A program compiled for one set of arguments: `run` it over a batch of points."""

    file: str
    name: str  # the name after `surface`
    params: dict[str, Any]  # the parameters' bound values (constants) by name
    warnings: list[BSDLWarning]
    lit: bool  # calls a lighting built-in (diffuse, specular, ...), itself or in a nested program
    traces: bool  # calls trace()
    reads_col: bool  # its result depends on the incoming colour
    body: Callable[[State], None]
    param_slots: list[tuple[Slot, Any, str]]
    images: list = field(default_factory=list)

    def run(self, host: Host, col: Any, wpos: Any, wnorm: Any, eye: Any, rdir: Any) -> Any:
        """The program's colour (m.Array3f) at each point of the batch, from the incoming colour
        and the hit (world position, BOOGA's normal, the ray's origin and unit direction)."""
        m = host.m
        ops = Ops(m)
        vars: dict[Any, Any] = {"Col": m.Array3f64(m.Array3f(col)), "WPos": wpos, "WNorm": wnorm, "Eye": eye,
                                "RDir": rdir, "Illum": (0.0, 0.0, 0.0), "LDir": (0.0, 0.0, 0.0), "LDist": 0.0}
        for slot, value, _kind in self.param_slots:
            vars[slot] = value
        st = State(ops, host, vars, True)
        try:
            self.body(st)
        except RecursionError:  # the closures nest as deeply as the program's tree
            raise BSLLimitError("the program nests too deeply to run (a very long chain of operators or nested "
                                "statements)", Loc(self.file, 1, 1)) from None
        colour = m.Array3f(ops.arr_vec(st.vars["Col"]))
        dr, width = ops.dr, ops.dr.width(wpos)
        if dr.width(colour) != width:  # a constant colour (a folded program): still one lane per point
            colour = dr.select(dr.full(m.Bool, True, width), colour, colour)
        return colour


class Compiler:
    """Compiles one program tree with its bound arguments (see `compile_program`)."""

    def __init__(self, tree: t.ProgramTree, loader: Loader, image_loader: ImageLoader, used_at: Loc | None,
                 depth: int = 0) -> None:
        self.tree, self.loader, self.image_loader = tree, loader, image_loader
        self.used_at, self.depth = used_at, depth
        self.ops = Ops(None)  # constants only
        self.warnings: list[BSDLWarning] = []
        self.lit = self.traces = self.reads_col = False
        self.col_assigned = False
        self.sites = itertools.count()
        self.parse_time = False  # compiling a parameter default: the empty context of §5.2
        self.images: list = []

    # ------------------------------------------------------------------ messages

    def loc(self, at: t.At) -> Loc:
        return Loc(self.tree.file, at[0], at[1])

    def _line(self, at: t.At) -> str | None:
        lines = self.tree.source.splitlines()
        return lines[at[0] - 1] if 0 < at[0] <= len(lines) else None

    def error(self, category: type[BSLError], message: str, at: t.At) -> BSLError:
        return category(message, self.loc(at), hint=used_by(self.used_at), source_line=self._line(at))

    def warn(self, message: str, at: t.At, category: type[BSLError] = BSLNameError) -> None:
        self.warnings.append(BSDLWarning(message, self.loc(at), category, used_by(self.used_at)))

    # ------------------------------------------------------------------ the program

    def program(self, arguments: tuple, scope: Scope | None = None, runtime_args: list[E] | None = None,
                outer_known: dict | None = None) -> tuple[Callable[[State], None], list, dict]:
        """(body, [(slot, initial value, kind)], names -> constant values) for the arguments:
        scene values for a top-level program (constants), compiled expressions for a nested one
        (`outer_known`: what the caller knows of its variables)."""
        params_scope = Scope(scope)
        # The caller's variables, by type only (the nested program may run anywhere): with an entry here
        # a branch or loop of the nested program that assigns one merges it (it was dropped as "declared
        # inside the branch").
        known: dict[Any, Known] = {k: Known(v.kind) for k, v in (outer_known or {}).items() if isinstance(k, Slot)}
        bound: list[tuple[Slot, Any, str]] = []
        setters: list[Callable[[State], None]] = []
        positional = list(arguments) if runtime_args is None else runtime_args
        if len(positional) > len(self.tree.params):
            extra = len(positional) - len(self.tree.params)
            self.warn(f"too many arguments for {self.tree.name}(): {len(self.tree.params)} parameters, "
                      f"{len(positional)} given; ignoring the last {extra}", (1, 1), BSLTypeError)
        names: dict[str, Any] = {}
        for i, param in enumerate(self.tree.params):
            duplicate = param.name in params_scope.names
            slot = Slot(param.name, param.type)
            if i < len(positional):
                if runtime_args is None:
                    kind, value = _scene_value(positional[i])
                    expr = _const(kind, value)
                else:
                    expr = positional[i]
            elif param.default is not None:
                self.parse_time = runtime_args is None
                expr = self.expr(param.default, params_scope, known)
                self.parse_time = False
            else:
                expr = _const(DECLARED_KINDS[param.type], ZERO[DECLARED_KINDS[param.type]])
            if duplicate:
                self.warn("One or more variables are already declared in this scope. Ignoring last declaration",
                          param.at, BSLNameError)
                continue
            params_scope.names[param.name] = slot
            known[slot] = Known(expr.kind, expr.const)
            if expr.is_const:
                bound.append((slot, expr.const, expr.kind))
                names[param.name] = expr.const
            else:
                setters.append(_store(slot, expr))
        body = self.block(self.tree.body, params_scope, known)
        if not setters:
            return body, bound, names

        def run(st: State) -> None:
            for s in setters:
                s(st)
            body(st)

        return run, bound, names

    # ------------------------------------------------------------------ statements

    def block(self, block: t.Block, outer: Scope, known: dict) -> Callable[[State], None]:
        scope = Scope(outer)
        steps: list[Callable[[State], None]] = []
        for decl in block.declarations:
            kind = DECLARED_KINDS[decl.type]
            entered = []
            for d in decl.declarators:
                if d.name in scope.names or any(s.name == d.name for s in entered):
                    self.warn("One or more variables are already declared in this scope. Ignoring last declaration",
                              d.at, BSLNameError)
                    continue
                slot = Slot(d.name, decl.type)
                init = self.expr(d.init, scope, known) if d.init is not None else None
                entered.append(slot)
                if init is None:
                    zero = ZERO[kind]
                    known[slot] = Known(kind, zero)
                    steps.append(_store(slot, _const(kind, zero)))
                else:
                    known[slot] = Known(init.kind, init.const)
                    steps.append(_store(slot, init))
            for slot in entered:  # a declaration's names are entered once it is complete (§5.1)
                scope.names[slot.name] = slot
        for stmt in block.statements:
            steps.append(self.stmt(stmt, scope, known))
        steps = [s for s in steps if s is not _NOTHING]

        def run(st: State) -> None:
            for s in steps:
                s(st)

        return run if len(steps) != 1 else steps[0]

    def stmt(self, s: t.Node, scope: Scope, known: dict) -> Callable[[State], None]:
        if isinstance(s, t.Block):
            return self.block(s, scope, known)
        if isinstance(s, t.Empty):
            return _NOTHING
        if isinstance(s, t.ExprStatement):
            if isinstance(s.expr, (t.Assign, t.Call)):
                e = self.expr(s.expr, scope, known)
                return lambda st: (e.fn(st), None)[1]
            self._names_only(s.expr, scope)  # §3.3: parsed, never evaluated
            return _NOTHING
        if isinstance(s, t.If):
            return self._if(s, scope, known)
        if isinstance(s, (t.While, t.For)):
            return self._loop(s, scope, known)
        if isinstance(s, t.ShaderCall):
            return self._shader_call(s, scope, known)
        raise AssertionError(type(s).__name__)

    def _if(self, s: t.If, scope: Scope, known: dict) -> Callable[[State], None]:
        self._check_body(s.then, s.at)
        if s.otherwise is not None:
            self._check_body(s.otherwise, s.at)
        cond = self.expr(s.cond, scope, known)
        if cond.is_const:
            truth = self.ops.truth(cond.const, cond.kind)
            branch = s.then if truth else s.otherwise
            return _NOTHING if branch is None else self.stmt(branch, scope, known)
        then_known, else_known = _copy(known), _copy(known)
        then = self.stmt(s.then, scope, then_known)
        other = self.stmt(s.otherwise, scope, else_known) if s.otherwise is not None else _NOTHING
        changed = self._merge(known, then_known, else_known, s.at)
        kinds = {slot: known[slot].kind for slot in changed}

        def run(st: State) -> None:
            mask = st.ops.truth(cond.fn(st), cond.kind)
            yes, no = st.fork(mask), st.fork(~mask)
            then(yes)
            other(no)
            for slot in changed:
                st.vars[slot] = st.ops.select(mask, yes.vars[slot], no.vars[slot], kinds[slot])

        return run

    def _loop(self, s: t.While | t.For, scope: Scope, known: dict) -> Callable[[State], None]:
        self._check_body(s.body, s.at)
        init = self.expr(s.init, scope, known) if isinstance(s, t.For) else None
        # A first pass finds what the body and the step assign: that is not constant in the loop
        # (its findings are dropped; the second pass reports them).
        saved = (len(self.warnings), len(self.images), self.lit, self.traces, self.reads_col, self.col_assigned)
        probe = _copy(known)
        self.stmt(s.body, scope, probe)
        if isinstance(s, t.For):
            self.expr(s.step, scope, probe)
        del self.warnings[saved[0]:], self.images[saved[1]:]
        self.lit, self.traces, self.reads_col, self.col_assigned = saved[2:]
        changed = [k for k, v in probe.items() if known.get(k) is not v and (k in known or isinstance(k, str))]
        for key in changed:
            known[key] = Known(probe[key].kind)
        entry = {k: known[k].kind for k in changed}
        cond = self.expr(s.cond, scope, known)
        body = self.stmt(s.body, scope, known)
        step = self.expr(s.step, scope, known) if isinstance(s, t.For) else None
        for key in changed:
            if known[key].kind != entry[key]:
                name = key if isinstance(key, str) else key.name
                raise self.error(BSLTypeError, f"{name} changes from {type_name(entry[key])} to "
                                 f"{type_name(known[key].kind)} inside the loop", s.at)
            known[key] = Known(entry[key])
        if cond.is_const and self.ops.truth(cond.const, cond.kind):
            raise self.error(BSLLimitError, "this loop never ends: its condition is always true", s.at)
        kinds = {key: known[key].kind for key in changed}
        where = self.loc(s.at)

        def run(st: State) -> None:
            dr = st.ops.dr
            if getattr(st.host, "symbolic", False):  # traced into a kernel (the path tracer): no dr.any
                raise BSLLimitError("while and for loops are not supported by the path tracer yet (use the "
                                    "whitted integrator)", where)
            if init is not None:
                init.fn(st)
            mask = st.ops.truth(cond.fn(st), cond.kind)
            mask = mask if st.active is True else st.ops.both(st.active, mask)
            for _ in range(MAX_LOOP_ITERATIONS):
                if mask is False or (not isinstance(mask, bool) and not dr.any(mask)):
                    return
                inner = st.fork(mask)
                body(inner)
                if step is not None:
                    step.fn(inner)
                for slot, kind in kinds.items():
                    st.vars[slot] = st.ops.select(mask, inner.vars[slot], st.vars[slot], kind)
                again = st.ops.truth(cond.fn(st), cond.kind)
                mask = st.ops.both(mask, again)
                dr.eval(mask, *(v for v in st.vars.values() if not is_const(v)))
            raise BSLLimitError(f"the loop did not end after {MAX_LOOP_ITERATIONS} iterations", where)

        return run

    def _check_body(self, body: t.Node, at: t.At) -> None:
        if isinstance(body, t.Empty):
            # The original crashes when such a body runs (§10); an empty body is said, not run.
            self.warn("an empty statement ';' as the body: the original crashed when it ran; it does nothing here",
                      body.at, BSLTypeError)

    def _merge(self, known: dict, a: dict, b: dict, at: t.At) -> list:
        """Join two branches' knowledge into `known`; the variables either may have changed."""
        changed = []
        for key in set(a) | set(b):
            old = known.get(key)
            if old is None and not isinstance(key, str):
                continue  # declared inside one branch: gone after it
            ka, kb = a.get(key, old), b.get(key, old)
            ka = ka if ka is not None else Known(CONTEXT_KINDS[key])
            kb = kb if kb is not None else Known(CONTEXT_KINDS[key])
            if ka is old and kb is old:
                continue
            if ka.kind != kb.kind:
                name = key if isinstance(key, str) else key.name
                raise self.error(BSLTypeError, f"{name} is a {type_name(ka.kind)} on some points and a "
                                 f"{type_name(kb.kind)} on others: BSL here needs one type per variable", at)
            same = ka.const is not _NOT_CONST and kb.const is not _NOT_CONST and _same(ka.const, kb.const)
            known[key] = Known(ka.kind, ka.const if same else _NOT_CONST)
            changed.append(key)
        return changed

    def _shader_call(self, s: t.ShaderCall, scope: Scope, known: dict) -> Callable[[State], None]:
        if not s.args:
            raise self.error(BSLTypeError, "shader() needs the name of a program (the original crashed here)", s.at)
        args = [self.expr(a, scope, known) for a in s.args]
        name = args[0]
        if not (name.is_const and name.kind == STRING):
            raise self.error(BSLTypeError, "shader()'s program name must be the same string on every point", s.at)
        if self.depth >= MAX_NESTED_PROGRAMS:
            raise self.error(BSLLimitError, f"shader() statements nest deeper than {MAX_NESTED_PROGRAMS} programs", s.at)
        program = name.const.rstrip('"')
        nested_tree = self.loader(program, self.tree.file)
        if nested_tree is None:
            self.warn(f"could not open shader program {program}: the statement is skipped (the original crashed)",
                      s.args[0].at, BSLNameError)
            return _NOTHING
        nested = Compiler(nested_tree, self.loader, self.image_loader, self.used_at, self.depth + 1)
        nested.sites = self.sites
        # Dynamic scoping (§6.7): the nested program resolves names through the caller's scope.
        body, bound, _names = nested.program((), scope, args[1:], known)
        # Bring the nested program's findings back: its warnings, what it does with the colour.
        self.warnings.extend(nested.warnings)
        self.images.extend(nested.images)
        self.lit |= nested.lit
        self.traces |= nested.traces
        if nested.reads_col and not self.col_assigned:
            self.reads_col = True
        self.col_assigned |= nested.col_assigned
        for key in ("Col", "WPos", "WNorm", "Eye", "RDir", "Illum", "LDir", "LDist"):  # RDir: through Eye
            known[key] = Known(CONTEXT_KINDS[key])
        assigned = _assigned_names(nested_tree)
        for key in list(known):  # the caller's variables the nested program may assign are no longer known
            if isinstance(key, Slot) and (assigned is None or key.name in assigned):
                known[key] = Known(known[key].kind)
        consts = list(bound)

        def run(st: State) -> None:
            for a in args:  # every argument is evaluated each time (§6.3)
                a.fn(st)
            for slot, value, _kind in consts:
                st.vars[slot] = value
            body(st)

        return run

    def image(self, name: str, at: t.At) -> Image | None:
        """texturemap's image by name (None, with the original's warning, where it cannot be read)."""
        try:
            image = self.image_loader(name, self.tree.file)
        except (OSError, ValueError) as err:
            self.warn(f'[ImageReader::createPixmap] couldn\'t read file "{name}" ({err}): black here', at, BSLNameError)
            return None
        if image is None:
            self.warn(f'[ImageReader::createPixmap] couldn\'t read file "{name}" (not found): black here', at,
                      BSLNameError)
            return None
        if image not in self.images:
            self.images.append(image)
        return image

    # ------------------------------------------------------------------ expressions

    def expr(self, e: t.Node, scope: Scope, known: dict) -> E:
        method = getattr(self, "_" + type(e).__name__)
        return method(e, scope, known)

    def _Number(self, e: t.Number, scope: Scope, known: dict) -> E:
        return _const(REAL, e.value)

    def _String(self, e: t.String, scope: Scope, known: dict) -> E:
        if e.value == "":
            self.warn("[RCString::operator(unsigned, unsigned)] index (1 or 0 ) out of range (an empty string)",
                      e.at, BSLTypeError)
        return _const(STRING, e.value)

    def _Paren(self, e: t.Paren, scope: Scope, known: dict) -> E:
        return self.expr(e.inner, scope, known)

    def _VectorLiteral(self, e: t.VectorLiteral, scope: Scope, known: dict) -> E:
        parts = [self.real_arg(self.expr(x, scope, known), x.at, "a vector's component") for x in e.items]
        if all(p.is_const for p in parts):
            return _const(VECTOR, tuple(p.const for p in parts))
        fns = [p.fn for p in parts]
        return E(VECTOR, _NOT_CONST, lambda st: st.ops.vec(*(f(st) for f in fns)))

    def _Name(self, e: t.Name, scope: Scope, known: dict) -> E:
        slot = scope.find(e.name)
        if slot is not None:
            k = known.get(slot)
            if k is None:  # declared in an enclosing program's block that has not run: its default
                k = Known(DECLARED_KINDS[slot.declared])
            if k.const is not _NOT_CONST:
                return _const(k.kind, k.const)
            return E(k.kind, _NOT_CONST, lambda st: st.vars[slot])
        if e.name in CONTEXT_KINDS:
            kind = CONTEXT_KINDS[e.name]
            if self.parse_time:
                return _const(kind, ZERO[kind] if kind == VECTOR else 0.0)
            if e.name == "Col" and not self.col_assigned:
                self.reads_col = True
            return E(kind, _NOT_CONST, context_reader(e.name))
        self.warn(f"Unknown Name: {e.name}", e.at, BSLNameError)
        return _const(REAL, 0.0)

    def _Negate(self, e: t.Negate, scope: Scope, known: dict) -> E:
        x = self.expr(e.operand, scope, known)
        if x.kind == STRING:
            x = self.real_arg(x, e.operand.at, "unary minus")
        if x.kind == REAL:
            return self._fold(REAL, [x], lambda ops, a: ops.mul(-1.0, a))
        if x.kind == VECTOR:
            return self._fold(VECTOR, [x], lambda ops, a: ops.vscale(a, -1.0))
        raise self.error(BSLTypeError, f"unary minus of a {type_name(x.kind)}", e.at)

    def _Assign(self, e: t.Assign, scope: Scope, known: dict) -> E:
        value = self.expr(e.value, scope, known)
        if e.op != "=":
            current = self._Name(t.Name(e.name_at, e.name), scope, known) if (scope.find(e.name) or e.name in
                                                                               CONTEXT_KINDS) else None
            if current is None:
                self.warn(f"Unknown Name: {e.name}", e.name_at, BSLNameError)
                fn = value.fn
                return E(REAL, _NOT_CONST, lambda st: (fn(st), 1.0)[1])
            value = self.binary(e.op[0], current, value, e.at)
        slot = scope.find(e.name)
        if slot is not None:
            known[slot] = Known(value.kind, value.const)
            store = _store(slot, value)
            return E(REAL, _NOT_CONST, lambda st: (store(st), 1.0)[1])
        if e.name in CONTEXT_KINDS:
            return self._assign_context(e, value, known)
        self.warn(f"Unknown Name: {e.name}", e.name_at, BSLNameError)
        fn = value.fn
        return E(REAL, _NOT_CONST, lambda st: (fn(st), 1.0)[1])

    def _assign_context(self, e: t.Assign, value: E, known: dict) -> E:
        name, kind = e.name, CONTEXT_KINDS[e.name]
        if value.kind != kind:
            raise self.error(BSLTypeError, f"can't convert {type_name(value.kind)} to {type_name(kind)}: {name} "
                             f"holds a {type_name(kind)}", e.at)
        if name == "Col":
            self.col_assigned = True
        if self.parse_time:
            return _const(REAL, 1.0)
        for stored in STORED_BY.get(name, (name,)):  # not `name` itself for OPos, TPos, ... (no vars entry)
            known[stored] = Known(CONTEXT_KINDS[stored])
        writer = context_writer(name)
        fn = value.fn
        return E(REAL, _NOT_CONST, lambda st: (writer(st, fn(st)), 1.0)[1])

    def _Binary(self, e: t.Binary, scope: Scope, known: dict) -> E:
        left = self.expr(e.left, scope, known)
        right = self.expr(e.right, scope, known)
        return self.binary(e.op, left, right, e.at)

    def binary(self, op: str, a: E, b: E, at: t.At) -> E:
        """a op b by §4.3's table; a blank cell there is a type error here."""
        if a.kind == STRING:
            return self._string_op(op, a, b, at)
        if b.kind == STRING and a.kind in (REAL, VECTOR):
            if a.kind == REAL or op in "*/":
                b = self.real_arg(b, at, f"'{op}'")
        ka, kb = a.kind, b.kind
        if OTHER in (ka, kb):
            raise self.error(BSLTypeError, f"operands of '{op}' that BSL cannot use (a 2-vector or a matrix)", at)
        fold = self._fold
        if ka == REAL and kb == REAL:
            table = {"+": lambda o, x, y: o.add(x, y), "-": lambda o, x, y: o.sub(x, y),
                     "*": lambda o, x, y: o.mul(x, y), "/": lambda o, x, y: o.div(x, y),
                     "%": lambda o, x, y: o.fmod(x, y), "^": lambda o, x, y: o.pow(x, y),
                     "<": lambda o, x, y: o.as_real(o.lt(x, y)), ">": lambda o, x, y: o.as_real(o.gt(x, y)),
                     "<=": lambda o, x, y: o.as_real(o.le(x, y)), ">=": lambda o, x, y: o.as_real(o.ge(x, y)),
                     "==": lambda o, x, y: o.as_real(o.eq(x, y)), "!=": lambda o, x, y: o.as_real(o.ne(x, y)),
                     "&&": lambda o, x, y: o.as_real(o.both(o.ne(x, 0.0), o.ne(y, 0.0))),
                     "||": lambda o, x, y: o.as_real(o.either(o.ne(x, 0.0), o.ne(y, 0.0)))}
            return fold(REAL, [a, b], table[op])
        if ka == VECTOR and kb == VECTOR:
            if op in ("+", "-"):
                return fold(VECTOR, [a, b], lambda o, x, y: o.vmap2(x, y, o.add if op == "+" else o.sub))
            if op == "*":
                return fold(VECTOR, [a, b], lambda o, x, y: o.cross(x, y))
            if op == "^":
                return fold(REAL, [a, b], lambda o, x, y: o.dot(x, y))
            if op in ("==", "!="):
                def close(o: Ops, x: Any, y: Any) -> Any:
                    c = [o.lt(o.abs(o.sub(o.comp(x, i), o.comp(y, i))), EPSILON) for i in range(3)]
                    all_close = o.both(o.both(c[0], c[1]), c[2])
                    return o.as_real(all_close if op == "==" else (not all_close if isinstance(all_close, bool)
                                                                    else ~all_close))
                return fold(REAL, [a, b], close)
        if ka == VECTOR and kb == REAL:
            if op == "*":
                return fold(VECTOR, [a, b], lambda o, x, y: o.vscale(x, y))
            if op == "/":
                if b.is_const and abs(b.const) < EPSILON:
                    raise self.error(BSLTypeError, "[Vector3D::operator/] division by zero", at)
                return fold(VECTOR, [a, b], lambda o, x, y: o.vscale(x, o.div(1.0, y)))
        if ka == REAL and kb == VECTOR and op == "*":
            return fold(VECTOR, [a, b], lambda o, x, y: o.vec(*(o.mul(x, o.comp(y, i)) for i in range(3))))
        raise self.error(BSLTypeError, f"[Value::operator{op}] operands {type_name(ka)} and {type_name(kb)} are "
                         "incompatible", at)

    def _string_op(self, op: str, a: E, b: E, at: t.At) -> E:
        if not (a.is_const and b.is_const):  # a string variable a nested program may have assigned, too
            raise self.error(BSLTypeError, f"'{op}' of a string and a value that differs from point to point", at)
        if op == "+":
            return _const(STRING, a.const + to_string(b.const, b.kind))
        if op in ("==", "!=", "<", ">", "<=", ">="):
            x, y = a.const, to_string(b.const, b.kind)
            result = {"==": x == y, "!=": x != y, "<": x < y, ">": x > y, "<=": x <= y, ">=": x >= y}[op]
            return _const(REAL, 1.0 if result else 0.0)
        raise self.error(BSLTypeError, f"[Value::operator{op}] operands String and {type_name(b.kind)} are "
                         "incompatible", at)

    def real_arg(self, x: E, at: t.At, what: str) -> E:
        """x converted to a real (§4.2): a real, or a string that is wholly a number."""
        if x.kind == REAL:
            return x
        if x.kind == STRING:
            if not x.is_const:  # a string variable a nested program may have assigned
                raise self.error(BSLTypeError, f"a string that is not known at load time ({what})", at)
            value = numeric_string(x.const)
            if value is None:
                raise self.error(BSLTypeError, f"can't convert string '{x.const}' to Real ({what})", at)
            return _const(REAL, value)
        raise self.error(BSLTypeError, f"can't convert {type_name(x.kind)} to Real ({what})", at)

    def vector_arg(self, x: E, at: t.At, what: str) -> E:
        if x.kind != VECTOR:
            raise self.error(BSLTypeError, f"can't convert {type_name(x.kind)} to Vector3D ({what})", at)
        return x

    def _fold(self, kind: str, args: list[E], fn: Callable[..., Any]) -> E:
        """fn over the arguments' values: computed now if all are constants."""
        if all(a.is_const for a in args):
            value = fn(self.ops, *(a.const for a in args))
            if isinstance(value, bool):
                value = 1.0 if value else 0.0
            return _const(kind, value)
        fns = [a.fn for a in args]
        if len(fns) == 1:
            f0 = fns[0]
            return E(kind, _NOT_CONST, lambda st: fn(st.ops, f0(st)))
        if len(fns) == 2:
            f0, f1 = fns
            return E(kind, _NOT_CONST, lambda st: fn(st.ops, f0(st), f1(st)))
        return E(kind, _NOT_CONST, lambda st: fn(st.ops, *(f(st) for f in fns)))

    def _Call(self, e: t.Call, scope: Scope, known: dict) -> E:
        spec = BUILTINS.get(e.name)
        if spec is None:
            self.warn(f"Unknown function name: {e.name}()", e.at, BSLNameError)
            return _const(REAL, 0.0)
        if len(e.args) != spec.arity:
            plural = "argument" if spec.arity == 1 else "arguments"
            self.warn(f"Function {e.name}() requires {spec.arity} {plural}", e.at, BSLNameError)
            return _const(REAL, 0.0)
        return spec.compile(self, e, scope, known)

    def _names_only(self, e: t.Node, scope: Scope) -> None:
        """The name checks of an expression that is never evaluated (its warnings, §3.3)."""
        if isinstance(e, t.Name):
            if scope.find(e.name) is None and e.name not in CONTEXT_KINDS:
                self.warn(f"Unknown Name: {e.name}", e.at, BSLNameError)
            return
        if isinstance(e, t.Assign) and scope.find(e.name) is None and e.name not in CONTEXT_KINDS:
            self.warn(f"Unknown Name: {e.name}", e.name_at, BSLNameError)
        for value in (getattr(e, f, None) for f in ("left", "right", "operand", "value", "inner")):
            if isinstance(value, t.Node):
                self._names_only(value, scope)
        for value in getattr(e, "items", ()) or getattr(e, "args", ()):
            self._names_only(value, scope)


def _assigned_names(tree: t.ProgramTree) -> set[str] | None:
    """The names a program assigns anywhere (`=`, `+=`, `++`, setx/setz), or None where it runs other
    programs (they may assign anything). A shader() call forgets only these of the caller's constants: a
    string parameter must stay a constant for a second shader(s, ...) (strings are always constants)."""
    names: set[str] = set()
    todo: list[Any] = [tree.body, *tree.params]
    while todo:
        node = todo.pop()
        if isinstance(node, t.ShaderCall):
            return None
        if isinstance(node, t.Assign):
            names.add(node.name)
        elif isinstance(node, t.Call) and node.name in ("setx", "sety", "setz") and node.args \
                and isinstance(node.args[0], t.Name):
            names.add(node.args[0].name)
        for value in (getattr(node, f) for f in getattr(node, "__dataclass_fields__", ())):
            if isinstance(value, t.Node):
                todo.append(value)
            elif isinstance(value, tuple):
                todo.extend(v for v in value if isinstance(v, t.Node))
    return names


def _NOTHING(st: State) -> None:  # noqa: N802 - a statement that does nothing
    return None


def _copy(known: dict) -> dict:
    return dict(known)


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    return type(a) is type(b) and a == b


def _store(slot: Slot, expr: E) -> Callable[[State], None]:
    fn = expr.fn
    return lambda st: st.vars.__setitem__(slot, fn(st))


def _scene_value(value: Any) -> tuple[str, Any]:
    """A scene argument as a BSL constant (§6.1: bound by position, no conversion)."""
    if isinstance(value, str):
        return STRING, value
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return REAL, float(value)
    if isinstance(value, (tuple, list)) and len(value) == 3:
        return VECTOR, tuple(float(c) for c in value)
    return OTHER, value


# ---------------------------------------------------------------------- entry point


def compile_program(tree: t.ProgramTree, arguments: tuple, loader: Loader, image_loader: ImageLoader,
                    used_at: Loc | None = None) -> Compiled:
    """The program of `tree` with the scene's `arguments` bound to its parameters by position."""
    c = Compiler(tree, loader, image_loader, used_at)
    try:
        body, bound, names = c.program(arguments)
    except RecursionError:  # compilation recurses over the tree: a very long chain of operators or statements
        raise BSLLimitError("the program nests too deeply to compile (a very long chain of operators or nested "
                            "statements)", Loc(tree.file, 1, 1), hint=used_by(used_at)) from None
    return Compiled(tree.file, tree.name, names, c.warnings, c.lit, c.traces, c.reads_col or not c.col_assigned, body, bound,
                    c.images)


