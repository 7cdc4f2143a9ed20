"""BSL, the original's shading language (bsl-reference.md): front end, compiler to drjit, built-ins.

    program = load_program(path, arguments, used_at=loc, search=[scene folder, cwd])
    colour = program.run(host, col, wpos, wnorm, eye, rdir)   # m.Array3f, one lane per point

- lexer.py, grammar.lark, syntax.py: the text -> tree.py's syntax tree (errors with a caret)
- values.py: types and operators over constants and drjit arrays
- compiler.py: the tree -> closures recording one vectorised drjit computation; `Host` is what
  a renderer provides (lights, shadow tests, `trace`, the object's transforms)
- builtins.py: the built-in functions; noise.py the noise tables; images.py texturemap's sampling

A program is compiled once per set of arguments and process (`load_program` caches it); its
closures record the same drjit kernels for every frame, so drjit compiles them once.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Sequence

import numpy as np

from bsdl.errors import NOWHERE, Loc

from .compiler import Compiled, Host, Image, compile_program
from .errors import BSLError, BSLLimitError, BSLNameError, BSLSyntaxError, BSLTypeError
from .syntax import parse_program
from .tree import ProgramTree

__all__ = ["BSLError", "BSLLimitError", "BSLNameError", "BSLSyntaxError", "BSLTypeError", "Compiled", "Host",
           "Image", "load_program", "parse_file", "program_summary"]


def parse_file(path: str) -> ProgramTree:
    """The syntax tree of a .bsl file (cached per file version)."""
    stat = os.stat(path)
    return _parse_file(os.path.abspath(path), stat.st_mtime_ns, stat.st_size, path)


@functools.lru_cache(maxsize=128)
def _parse_file(abspath: str, mtime_ns: int, size: int, shown: str) -> ProgramTree:
    with open(abspath, "rb") as f:
        text = f.read().decode("latin-1")  # 1996 files: comments may be Latin-1
    return parse_program(text, shown)


def load_program(path: str, arguments: Sequence = (), used_at: Loc | None = None,
                 search: Sequence[str] = ()) -> Compiled:
    """The program in `path` compiled with the scene's `arguments` (by position, §6.1). Nested
    programs and images are looked up beside the program, then in `search`. Raises BSLError
    (a syntax error, a type error, a missing file, ...); recoverable problems are in `.warnings`."""
    try:
        stat = os.stat(path)
        if not os.path.isfile(path):
            raise IsADirectoryError(path)
    except OSError as err:  # a BSLError naming the file, as the scene's other problems are reported
        raise BSLError(f"cannot read shader program {path}: {err.strerror or type(err).__name__}",
                       used_at or NOWHERE) from None  # at the scene's shader texture, where there is one
    return _load(os.path.abspath(path), stat.st_mtime_ns, stat.st_size, path, _hashable(arguments), used_at,
                 tuple(search))


def _hashable(values: Sequence) -> tuple:
    return tuple(tuple(v) if isinstance(v, list) else v for v in values)


@functools.lru_cache(maxsize=256)
def _load(abspath: str, mtime_ns: int, size: int, shown: str, arguments: tuple, used_at: Loc | None,
          search: tuple[str, ...]) -> Compiled:
    tree = _parse_file(abspath, mtime_ns, size, shown)

    def find(name: str, caller: str) -> str | None:
        for folder in (os.path.dirname(caller), *search):
            candidate = os.path.join(folder, name)
            if os.path.isfile(candidate):
                return candidate
        return None

    def program(name: str, caller: str) -> ProgramTree | None:
        found = find(name, caller)
        return parse_file(found) if found else None

    def image(name: str, caller: str) -> Image | None:
        found = find(name, caller)
        return _image(os.path.abspath(found), name) if found else None

    return compile_program(tree, arguments, program, image, used_at)


@functools.lru_cache(maxsize=32)
def _image(path: str, name: str) -> Image:
    from materials.images import load_rgb

    pixels = np.ascontiguousarray(load_rgb(path)[::-1])  # BSL's row 0 is the bottom row (§9.7)
    pixels.setflags(write=False)
    return Image(name, pixels, pixels.shape[1], pixels.shape[0])


def program_summary(path: str) -> str:
    """`name(type param = default, ...)` of a .bsl file, for `render-anim info`."""
    tree = parse_file(path)
    params = ", ".join(f"{p.type} {p.name}" + (" = ..." if p.default is not None else "") for p in tree.params)
    return f"{tree.name}({params})"
