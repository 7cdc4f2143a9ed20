"""A persistent cache of parsed (and modelled) scenes, in the user's cache folder.

A big scene parses in about a second, and every `render-anim` command parses it again; the
cache turns a second run into a read. An entry is found by a key over everything the result
depends on that can be known before parsing (this package's code and version, Python, the
preprocessor, `strict`, the path as given, the working directory and the preprocessed text,
which holds every #included file), and is used only if the files the parse read are unchanged
(file proxies and their #included files, the images and programs it names) and the names that
resolved to nothing still do.

Entries are pickles, and unpickling runs code: an entry is unpickled only if its HMAC, keyed
with a per-user secret kept beside the entries, matches, and only in a folder that no one else
can write. Anything wrong (a foreign, truncated or corrupt entry, a folder others can write)
makes the cache step aside: the scene is parsed, and the entry rewritten where that is safe.

Size bound: at most MAX_ENTRIES entries and MAX_BYTES bytes; the least recently used entries
(a hit refreshes an entry's mtime) are removed after each write.
"""

from __future__ import annotations

import dataclasses
import functools
import gc
import hashlib
import hmac
import io
import json
import os
import pickle
import re
import shutil
import stat
import struct
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from .nodes import Scene
from .preprocess import PreprocessedSource, find_cpp

MAGIC = b"BSDLSCN\x00"
FORMAT = 1  # bump when the entry layout or the pickled representation changes
MAX_ENTRIES = 64
MAX_BYTES = 512 << 20
SECRET_NAME = "secret"
ENTRY_SUFFIX = ".scene"
_STALE_TEMP_S = 3600.0  # a temporary file this old belongs to a writer that died
# A hit refreshes its entry's mtime (for trimming) only if older than this: utime can cost
# 10 ms on overlay file systems, and hour resolution is enough to pick what to drop.
_TOUCH_AFTER_S = 3600.0
# magic, format, key digest (32), MAC (32), length of the dependency JSON
_HEADER = struct.Struct(f"<{len(MAGIC)}sI32s32sQ")
_MAC_OFFSET = len(MAGIC) + 4 + 32
# A string literal of the preprocessed text (as the lexer's STRING): the names a scene can give
# to files (programs, images, file proxies) are among them.
_STRING = re.compile(r'"([^"\n]*)"')


def user_cache_dir() -> Path:
    """The folder for render-anim's caches: RENDER_ANIM_CACHE_DIR, else
    $XDG_CACHE_HOME/render-anim, else ~/.cache/render-anim."""
    override = os.environ.get("RENDER_ANIM_CACHE_DIR")
    if override:
        return Path(override)
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg) if xdg else Path.home() / ".cache"
    return base / "render-anim"


@dataclasses.dataclass(frozen=True, slots=True)
class ParsedUnit:
    """One file the parser parsed (the scene or a file proxy): its preprocessed text and the
    files its line markers name (itself and what it #included)."""

    path: str
    text: str
    files: tuple[str, ...]


@dataclasses.dataclass(frozen=True, slots=True)
class SceneCache:
    """The scene entries in one checked folder, authenticated with the user's secret."""

    folder: Path
    secret: bytes

    def key(self, scene_file: str, source: PreprocessedSource, *, strict: bool, preprocessor: str) -> bytes | None:
        """The entry key: a digest of what the parse depends on that is known before parsing
        (None where that cannot be known: a working directory that was removed)."""
        try:
            cpp = _cpp_identity() if source.engine == "cpp" else None
            head = [FORMAT, code_fingerprint(), sys.version, strict, preprocessor, source.engine, cpp, scene_file,
                    os.getcwd()]
        except OSError:
            return None
        digest = hashlib.sha256(json.dumps(head).encode())
        digest.update(b"\0")
        digest.update(source.text.encode("utf-8", "surrogatepass"))
        return digest.digest()

    def entry_path(self, key: bytes) -> Path:
        """Where the entry of `key` lives."""
        return self.folder / (key.hex()[:40] + ENTRY_SUFFIX)

    def load(self, key: bytes) -> Scene | None:
        """The cached scene of `key`, or None if there is none that is valid and up to date."""
        path = self.entry_path(key)
        try:
            fd = os.open(path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0))
        except OSError:
            return None
        try:
            with os.fdopen(fd, "rb") as fh:
                age = time.time() - os.fstat(fh.fileno()).st_mtime
                data = fh.read()
        except OSError:
            return None
        deps, payload = self._open_entry(data, key)
        if payload is None or not _deps_unchanged(deps):
            return None
        try:
            scene = _loads(payload)
        except Exception:  # noqa: BLE001 - authentic but unloadable (a class renamed since): a miss
            return None
        if not isinstance(scene, Scene):
            return None
        if age > _TOUCH_AFTER_S:
            try:
                os.utime(path)  # least recently used goes first when the cache is trimmed
            except OSError:
                pass
        return scene

    def save(self, key: bytes, scene: Scene, units: list[ParsedUnit]) -> None:
        """Store `scene` under `key` with the dependencies of `units` (atomically; a scene
        that cannot be pickled or a dependency that cannot be read is not cached)."""
        deps = _dependencies(units)
        if deps is None:
            return
        try:
            payload = _dumps(scene)
        except Exception:  # noqa: BLE001 - e.g. RecursionError on a very deep scene: just no entry
            return
        if len(payload) > MAX_BYTES:
            return
        deps_json = json.dumps(deps, sort_keys=True).encode()
        header = _HEADER.pack(MAGIC, FORMAT, key, b"\0" * 32, len(deps_json))
        mac = self._mac(header, deps_json, payload)
        header = header[:_MAC_OFFSET] + mac + header[_MAC_OFFSET + 32:]
        try:
            fd, tmp = tempfile.mkstemp(dir=self.folder, prefix=".tmp-", suffix=ENTRY_SUFFIX)
        except OSError:
            return
        try:
            with os.fdopen(fd, "wb") as fh:
                fh.write(header)
                fh.write(deps_json)
                fh.write(payload)
            # A crash before the rename leaves a temporary file; after it, a complete entry (its
            # MAC catches a file the crash truncated, so no fsync is needed).
            os.replace(tmp, self.entry_path(key))
        except OSError:
            _unlink(tmp)
            return
        self.trim()

    def trim(self) -> None:
        """Keep the MAX_ENTRIES most recently used entries within MAX_BYTES; remove temporary
        files of writers that died."""
        entries = []
        now = time.time()
        try:
            with os.scandir(self.folder) as it:
                for entry in it:
                    if not entry.name.endswith(ENTRY_SUFFIX):
                        continue
                    try:
                        st = entry.stat(follow_symlinks=False)
                    except OSError:
                        continue
                    if entry.name.startswith(".tmp-"):
                        if now - st.st_mtime > _STALE_TEMP_S:
                            _unlink(entry.path)
                        continue
                    entries.append((st.st_mtime, st.st_size, entry.path))
        except OSError:
            return
        entries.sort(reverse=True)
        total = 0
        for i, (_, size, path) in enumerate(entries):
            total += size
            if i >= MAX_ENTRIES or total > MAX_BYTES:
                _unlink(path)

    def _mac(self, header: bytes, deps_json: bytes, payload: bytes | memoryview) -> bytes:
        mac = hmac.new(self.secret, digestmod=hashlib.sha256)
        mac.update(header[:_MAC_OFFSET])
        mac.update(header[_MAC_OFFSET + 32:])
        mac.update(deps_json)
        mac.update(payload)
        return mac.digest()

    def _open_entry(self, data: bytes, key: bytes) -> tuple[dict[str, str | None], memoryview | None]:
        """The dependencies and payload of an authentic entry for `key`, else ({}, None)."""
        if len(data) < _HEADER.size:
            return {}, None
        magic, fmt, entry_key, mac, deps_len = _HEADER.unpack_from(data)
        if magic != MAGIC or fmt != FORMAT or entry_key != key or _HEADER.size + deps_len > len(data):
            return {}, None
        view = memoryview(data)
        header = bytes(view[: _HEADER.size])
        deps_json = bytes(view[_HEADER.size : _HEADER.size + deps_len])
        payload = view[_HEADER.size + deps_len :]
        if not hmac.compare_digest(mac, self._mac(header, deps_json, payload)):
            return {}, None
        try:
            deps = json.loads(deps_json)
        except ValueError:
            return {}, None
        if not isinstance(deps, dict):
            return {}, None
        return deps, payload


def open_cache(enabled: bool | None = None) -> SceneCache | None:
    """The scene cache to use, or None: `enabled` False, or None with RENDER_ANIM_NO_CACHE=1,
    or a cache folder that is missing and cannot be made, or that others could write."""
    if enabled is False or enabled is None and os.environ.get("RENDER_ANIM_NO_CACHE") == "1":
        return None
    try:
        folder = user_cache_dir() / "scenes"  # Path.home() raises RuntimeError without a home
        folder.parent.mkdir(parents=True, exist_ok=True)
        try:
            folder.mkdir(mode=0o700)
        except FileExistsError:
            pass
        if not _private(os.lstat(folder), directory=True):
            return None
        secret = _secret(folder)
    except (OSError, RuntimeError):
        return None
    return SceneCache(folder, secret) if secret is not None else None


@functools.cache  # the package's files do not change under a running parse that matters
def code_fingerprint() -> str:
    """A digest of this package's files (names, sizes, mtimes), the distribution's version and
    that of Triangle (the building system's triangles come from it): a developer editing the
    parser must not get scenes parsed by the old code."""
    root = Path(__file__).resolve().parent
    digest = hashlib.sha256(f"{_distribution_version()}\0triangle {dist_info_version('triangle')}".encode())
    for folder, dirs, files in os.walk(root):
        dirs[:] = sorted(d for d in dirs if d != "__pycache__")
        for name in sorted(files):
            if name.endswith((".py", ".lark")):
                path = os.path.join(folder, name)
                st = os.stat(path)
                digest.update(f"{os.path.relpath(path, root)}\0{st.st_size}\0{st.st_mtime_ns}\0".encode())
    return digest.hexdigest()


def dist_info_version(package: str) -> str | None:
    """The version in an installed wheel's `<name>-<version>.dist-info` folder name (PEP 427):
    what importlib.metadata would read, without its import and METADATA parsing (25-40 ms, a
    tenth of a cached start; renderfarm.versions reads the renderer's versions the same way)."""
    prefix = package.replace("-", "_").lower() + "-"
    for entry in sys.path:
        try:
            names = os.listdir(entry or ".")
        except OSError:
            continue
        for name in names:
            if name.endswith(".dist-info") and name.lower().startswith(prefix):
                return name[len(prefix) : -len(".dist-info")]
    return None


def _distribution_version() -> str:
    """render-anim's installed version."""
    return dist_info_version("render-anim") or "unknown"


def _cpp_identity() -> list[Any] | None:
    """Which cpp program runs (path and file identity: an upgrade changes its output)."""
    cpp = find_cpp()
    if cpp is None:
        return None
    found = shutil.which(cpp) or cpp
    try:
        real = os.path.realpath(found)
        st = os.stat(real)
    except OSError:
        return [cpp, None]
    return [cpp, real, st.st_size, st.st_mtime_ns]


def _private(st: os.stat_result, *, directory: bool) -> bool:
    """Owned by this user and writable by no one else (a directory; a file: readable by no one else)."""
    if directory and not stat.S_ISDIR(st.st_mode) or not directory and not stat.S_ISREG(st.st_mode):
        return False
    if hasattr(os, "geteuid") and st.st_uid != os.geteuid():
        return False
    return st.st_mode & (0o022 if directory else 0o077) == 0


def _secret(folder: Path) -> bytes | None:
    """The per-user MAC key in `folder`, created (mode 0600) on first use; None if the file
    there is not private."""
    path = folder / SECRET_NAME
    for _ in range(2):
        try:
            fd = os.open(path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0))
        except FileNotFoundError:
            _create_secret(path)
            continue
        with os.fdopen(fd, "rb") as fh:
            if not _private(os.fstat(fh.fileno()), directory=False):
                return None
            secret = fh.read(64)
        if len(secret) == 32:
            return secret
        _create_secret(path, replace=True)  # damaged: old entries become unreadable, which is safe
    return None


def _create_secret(path: Path, *, replace: bool = False) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-")  # mkstemp creates it 0600
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(os.urandom(32))
        if replace:
            os.replace(tmp, path)
            return
        try:
            # link, not rename: of two processes creating it at once, the first one wins and the
            # other reads that secret, so neither's entries are orphaned.
            os.link(tmp, path)
        except FileExistsError:
            pass
    finally:
        _unlink(tmp)


def _unlink(path: str | os.PathLike[str]) -> None:
    try:
        os.unlink(path)
    except OSError:
        pass


def _file_state(path: str) -> str | None:
    """A file's content digest, None if there is no such file (as `_resolve_file` sees it)."""
    if not os.path.isfile(path):
        return None
    with open(path, "rb") as fh:
        return hashlib.file_digest(fh, "sha256").hexdigest()


def _dependencies(units: list[ParsedUnit]) -> dict[str, str | None] | None:
    """What to check on a hit: the digest of every file the parse read but the scene's own
    (`units[-1]`, recorded last: its text and every file it #included are in the key already),
    and the state of every path a name in the scenes could resolve to (the builder resolves a
    name in the parsed file's folder, then in the working directory). None if a file cannot be
    read."""
    try:
        bases = {os.getcwd()} | {str(Path(unit.path).parent) for unit in units}
        paths: set[str] = set()
        for k, unit in enumerate(units):
            if k < len(units) - 1:  # a file proxy: its content is not in the key
                paths.add(unit.path)
                paths.update(unit.files)
            names = set(_STRING.findall(unit.text))
            names.discard("")
            paths.update(os.path.join(base, name) for name in names for base in bases)
        return {path: _file_state(path) for path in sorted(paths)}
    except OSError:
        return None


def _deps_unchanged(deps: dict[str, str | None]) -> bool:
    try:
        return all(_file_state(path) == state for path, state in deps.items())
    except (OSError, TypeError, ValueError):
        return False


# ----------------------------------------------------------------------------- serialisation

_FIELD_NAMES: dict[type, tuple[str, ...] | None] = {}
_SET = object.__setattr__


def _node(cls: type, names: tuple[str, ...], values: tuple) -> object:
    """Rebuild a frozen dataclass node as the default unpickling does (without calling __init__),
    minus its per-object `dataclasses.fields()` walk, which made loading three times slower."""
    obj = cls.__new__(cls)
    for name, value in zip(names, values):
        _SET(obj, name, value)
    return obj


def _field_names(cls: type) -> tuple[str, ...] | None:
    names = _FIELD_NAMES.get(cls, ())
    if names == ():
        names = None
        if dataclasses.is_dataclass(cls) and cls.__module__.startswith("bsdl.") and not issubclass(cls, BaseException):
            names = tuple(f.name for f in dataclasses.fields(cls))
        _FIELD_NAMES[cls] = names
    return names


class _Pickler(pickle.Pickler):
    def reducer_override(self, obj: object) -> Any:  # noqa: ANN401 - pickle's protocol
        names = _field_names(type(obj))
        if names is None:
            return NotImplemented
        return _node, (type(obj), names, tuple(getattr(obj, name) for name in names))


# What an entry may name besides this package's classes: a second fence behind the MAC.
_ALLOWED_GLOBALS = {
    ("bsdl.cache", "_node"), ("builtins", "frozenset"), ("builtins", "set"), ("builtins", "complex"),
    ("builtins", "slice"), ("builtins", "range"), ("builtins", "bytearray"), ("copyreg", "_reconstructor"),
    ("numpy", "ndarray"), ("numpy", "dtype"), ("numpy.core.multiarray", "_reconstruct"),
    ("numpy._core.multiarray", "_reconstruct"), ("numpy.core.multiarray", "scalar"),
    ("numpy._core.multiarray", "scalar"),
}  # fmt: skip


class _Unpickler(pickle.Unpickler):
    def find_class(self, module: str, name: str) -> Any:  # noqa: ANN401 - pickle's protocol
        if (module, name) in _ALLOWED_GLOBALS:
            return super().find_class(module, name)
        # Only a class this package defines, named directly (a dotted name reaches attributes,
        # such as a module a bsdl module imported).
        found = super().find_class(module, name) if module.startswith("bsdl.") and "." not in name else None
        if isinstance(found, type) and found.__module__.startswith("bsdl."):
            return found
        raise pickle.UnpicklingError(f"{module}.{name} is not a scene class")


def _dumps(scene: Scene) -> bytes:
    out = io.BytesIO()
    _Pickler(out, protocol=5).dump(scene)
    return out.getvalue()


def _loads(payload: bytes | memoryview) -> object:
    # A scene is 10^5 acyclic containers: without the collector's passes over them, loading
    # takes half the time.
    enabled = gc.isenabled()
    gc.disable()
    try:
        return _Unpickler(io.BytesIO(payload)).load()
    finally:
        if enabled:
            gc.enable()
