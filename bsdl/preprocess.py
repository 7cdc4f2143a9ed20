"""The C preprocessor stage: scene text through GNU cpp (as the original did) or pcpp.

The original BOOGA piped every scene through /usr/bin/cpp. We run the same program when it is
installed: it is exact (predefined `linux`/`unix`, GNU include rules) and fast (about 50 MB/s,
where pure-Python pcpp manages about 0.4 MB/s). Where no cpp exists, pcpp (a real C99
preprocessor library) takes over. Both emit line markers that the lexer uses to report
positions in the original files.
"""

from __future__ import annotations

import io
import os
import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

from .errors import (
    BSDLFileNotFound,
    BSDLIncludeError,
    BSDLLimitError,
    BSDLPreprocessError,
    Diagnostics,
    Loc,
    decode_source,
)

# Macro bombs (#define x2 x1 x1 ...) expand exponentially; refuse output beyond this size.
MAX_OUTPUT_BYTES = 512 * 1024 * 1024
CPP_TIMEOUT_S = 300.0
# GNU cpp in its default gnu dialect predefines these; a Python preprocessor must add them.
PREDEFINED_MACROS = {"linux": "1", "unix": "1", "__linux__": "1", "__unix__": "1"}

# Directives that GNU cpp accepts and pcpp does not interpret: left in the output (the lexer
# reads `#line` markers and ignores the rest of `#` lines).
_PASS_THROUGH_DIRECTIVES = frozenset({"line", "pragma", "ident", "sccs", "assert", "unassert"})
_DIAG = re.compile(r"^(?P<file>.+?):(?P<line>\d+):(?:(?P<col>\d+):)? (?P<kind>fatal error|error|warning): (?P<msg>.*)$")


@dataclass(frozen=True, slots=True)
class PreprocessedSource:
    """Preprocessor output with line markers, plus what produced it."""

    text: str
    engine: str


def include_search_path(scene_file: str, including_file: str | None = None) -> tuple[str, ...]:
    """Where `#include "x"` looks: the including file's folder first, then the scene's folder."""
    folders = [str(Path(including_file or scene_file).parent), str(Path(scene_file).parent)]
    return tuple(dict.fromkeys(os.path.abspath(f or ".") for f in folders))


def find_cpp() -> str | None:
    """The GNU C preprocessor to use, or None (then pcpp is used)."""
    override = os.environ.get("RENDER_ANIM_CPP")
    if override is not None:
        return override or None
    return shutil.which("cpp")


def preprocess(scene_file: str, diagnostics: Diagnostics, engine: str = "auto") -> PreprocessedSource:
    """Run the scene file through the C preprocessor; `engine` is auto, cpp or pcpp."""
    if not os.path.isfile(scene_file):
        raise BSDLFileNotFound(f"scene file not found: {scene_file}", Loc(scene_file, 0, 0))
    cpp = find_cpp() if engine in ("auto", "cpp") else None
    if engine == "cpp" and cpp is None:
        raise BSDLPreprocessError("GNU cpp was requested but is not installed (apt-get install cpp)")
    if cpp is not None:
        return _run_cpp(cpp, scene_file, diagnostics)
    return _run_pcpp(scene_file, diagnostics)


def _size_text(size: int) -> str:
    return f"{size >> 20} MiB" if size >= 1 << 20 else f"{size} bytes"




def _run_cpp(cpp: str, scene_file: str, diagnostics: Diagnostics) -> PreprocessedSource:
    scene_dir = str(Path(scene_file).parent)
    cmd = [cpp, "-x", "c", "-fdiagnostics-plain-output", "-fno-diagnostics-show-caret", "-I", scene_dir, scene_file]
    with tempfile.TemporaryFile() as err:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=err, stdin=subprocess.DEVNULL)
        assert proc.stdout is not None
        chunks: list[bytes] = []
        size = 0
        try:
            while chunk := proc.stdout.read(1 << 20):
                size += len(chunk)
                if size > MAX_OUTPUT_BYTES:
                    proc.kill()
                    raise BSDLLimitError(
                        f"preprocessed scene exceeds {_size_text(MAX_OUTPUT_BYTES)} (runaway macro expansion?)",
                        Loc(scene_file, 0, 0),
                    )
                chunks.append(chunk)
            proc.wait(timeout=CPP_TIMEOUT_S)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        err.seek(0)
        stderr = decode_source(err.read())
    first_error: BSDLPreprocessError | None = None
    for line in stderr.splitlines():
        m = _DIAG.match(line)
        if not m:
            continue
        loc = Loc(m["file"], int(m["line"]), int(m["col"] or 1))
        msg = m["msg"]
        if m["kind"] == "warning":
            diagnostics.warn(f"preprocessor: {msg}", loc, BSDLPreprocessError)
        elif first_error is None:
            first_error = _classify_cpp_error(msg, loc, include_search_path(scene_file, loc.file))
    if first_error is not None:
        raise first_error
    if proc.returncode != 0:
        raise BSDLPreprocessError(f"cpp failed (exit {proc.returncode}): {stderr.strip()[:500]}", Loc(scene_file, 0, 0))
    return PreprocessedSource(decode_source(b"".join(chunks)), "cpp")


def _classify_cpp_error(msg: str, loc: Loc, search: tuple[str, ...]) -> BSDLPreprocessError:
    if "No such file or directory" in msg:
        name = msg.split(":", 1)[0]
        return BSDLIncludeError(
            f"include file not found: {name}",
            loc,
            hint="searched: " + ", ".join(search),
        )
    if "nested depth" in msg or "#include nested" in msg:
        return BSDLIncludeError("recursive #include (include nesting too deep)", loc, hint=msg)
    return BSDLPreprocessError(msg, loc)


class _Pcpp:
    """pcpp configured like GNU cpp, reporting through our error types."""

    def __init__(self, scene_file: str, diagnostics: Diagnostics) -> None:
        import pcpp  # imported lazily: only needed where GNU cpp is missing

        outer = self

        class Preprocessor(pcpp.Preprocessor):
            def on_error(self, file, line, msg):  # noqa: ANN001 - pcpp's signature
                last = getattr(self, "lastdirective", None)
                if (not file or file == "unknown" or not line) and last is not None:
                    # pcpp gives no position for some errors (an empty #if): use the directive's.
                    loc = outer._line_loc(last.source, last.lineno, last.value)
                else:
                    loc = Loc(file or scene_file, line or 0, 1)
                outer.errors.append(BSDLPreprocessError(msg.strip(), loc))

            def on_directive_unknown(self, directive, toks, ifpassthru, precedingtoks):  # noqa: ANN001
                # pcpp only prints #error/#warning and passes unknown directives through, where
                # GNU cpp fails on #error and on invalid directives: do as cpp does.
                name = directive.value
                loc = outer._line_loc(directive.source, directive.lineno, name)
                text = "".join(tok.value for tok in toks).strip()
                if name == "error":
                    outer.errors.append(BSDLPreprocessError(f"#error {text}".rstrip(), loc))
                    return True
                if name == "warning":
                    outer.diagnostics.warn(f"preprocessor: #warning {text}".rstrip(), loc, BSDLPreprocessError)
                    return True
                if name in _PASS_THROUGH_DIRECTIVES or name.isdigit():
                    return None
                outer.errors.append(BSDLPreprocessError(f"invalid preprocessing directive #{name}", loc))
                return True

            def on_include_not_found(self, is_malformed, is_system_include, curdir, includepath):  # noqa: ANN001
                # Report at the directive; pcpp gives no position here, so we find it below.
                raise BSDLIncludeError(
                    f"include file not found: {includepath}",
                    outer._directive_loc(includepath),
                    hint="searched: " + ", ".join(outer.search),
                )

        self.errors: list[BSDLPreprocessError] = []
        self.scene_file = scene_file
        self.search = include_search_path(scene_file)
        self.pp = Preprocessor()
        self.pp.line_directive = "#line"
        for name, value in PREDEFINED_MACROS.items():
            self.pp.define(f"{name} {value}")
        self.pp.add_path(str(Path(scene_file).parent))
        if os.path.isabs(scene_file):
            # pcpp rewrites file names relative to the working directory; GNU cpp keeps them as
            # given (absolute here), and locations must not depend on the preprocessor.
            self.pp.rewrite_paths = []
        self.diagnostics = diagnostics

    def _line_loc(self, source: str | None, line: int | None, word: str) -> Loc:
        """Where `word` (a directive name) is on line `line` of `source`."""
        source = source or self.scene_file
        try:
            with open(source, "rb") as fh:
                for number, raw in enumerate(fh, start=1):
                    if number == line:
                        text = raw.decode("latin-1")
                        col = text.find(word, text.find("#") + 1)
                        return Loc(source, number, col + 1 if col >= 0 else 1)
        except OSError:
            pass
        return Loc(source, line or 0, 1)

    def _directive_loc(self, includepath: str) -> Loc:
        source = getattr(self.pp, "source", None) or self.scene_file
        try:
            with open(source, "rb") as fh:
                for number, raw in enumerate(fh, start=1):
                    text = raw.decode("latin-1")
                    if "#" in text and "include" in text and includepath in text:
                        return Loc(source, number, text.index(includepath) + 1)
        except OSError:
            pass
        return Loc(source, 0, 0)

    def run(self) -> str:
        with open(self.scene_file, "rb") as fh:
            text = decode_source(fh.read())
        try:
            self.pp.parse(text, self.scene_file)
            out = io.StringIO()
            self.pp.write(out)
        except RecursionError:
            raise BSDLIncludeError("recursive #include (include nesting too deep)", Loc(self.scene_file, 0, 0)) from None
        if self.errors:
            raise self.errors[0]
        return out.getvalue()


def _run_pcpp(scene_file: str, diagnostics: Diagnostics) -> PreprocessedSource:
    runner = _Pcpp(scene_file, diagnostics)
    return PreprocessedSource(runner.run(), "pcpp")
