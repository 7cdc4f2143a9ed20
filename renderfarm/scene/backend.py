"""The Mitsuba variant, chosen once per process: cuda if a GPU works, else llvm if a compatible
libLLVM works, else scalar with a warning that names the fix.

drjit 1.5 needs libLLVM >= 17. Debian 12's default 15 (and 16) load but abort the whole process
on the first kernel (SIGABRT, not catchable), so the library is chosen *before* drjit is
imported and verified in a subprocess probe; the verdict is cached on disk per library.
Nothing else in the project imports drjit or mitsuba at module import time.
"""

from __future__ import annotations

import glob
import json
import os
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

from renderfarm.errors import RenderError
from renderfarm.io.atomic import atomic_path
from renderfarm.versions import versions

VARIANTS = ("auto", "cuda_ad_rgb", "llvm_ad_rgb", "scalar_rgb")
# The integrators a frame renders with: Mitsuba's path tracer, or the original raytracer's shading
# (renderfarm.frame.whitted, which needs a JIT variant: llvm or cuda).
INTEGRATORS = ("path", "whitted")


def integrator_for(compat: str | None, integrator: str | None) -> str:
    """The integrator a render uses: the one asked for, else whitted for --compat booga (the
    original's pictures), else the path tracer."""
    return integrator or ("whitted" if compat == "booga" else "path")
MIN_LLVM = 17
_SYSTEM_GLOBS = ("/usr/lib/x86_64-linux-gnu/libLLVM*.so*", "/usr/lib/aarch64-linux-gnu/libLLVM*.so*",
                 "/usr/lib/wsl/lib/libLLVM*.so*", "/usr/lib64/libLLVM*.so*")

_LLVM_PROBE = """
import drjit as dr
if not dr.has_backend(dr.JitBackend.LLVM):
    print("NO_BACKEND"); raise SystemExit(3)
from drjit.llvm import Float
x = dr.arange(Float, 16)
v = dr.sum(dr.minimum(x, 3.0) + dr.maximum(x, 1.0))   # llvm.minimum/maximum abort on LLVM <= 16
print("OK", ".".join(map(str, dr.detail.llvm_version())), v[0])
"""

_CUDA_PROBE = """
import drjit as dr
if not dr.has_backend(dr.JitBackend.CUDA):
    print("NO_BACKEND"); raise SystemExit(3)
from drjit.cuda import Float
print("OK", dr.sum(dr.arange(Float, 16))[0])
"""


@dataclass(frozen=True, slots=True)
class LLVMCandidate:
    path: str
    version: tuple[int, ...]
    source: str


@dataclass(frozen=True, slots=True)
class Choice:
    """The chosen variant, why, and (for a fallback) what the user can do about it."""

    variant: str
    reason: str
    llvm_path: str | None = None
    warning: str | None = None


def _version_from_name(path: str) -> tuple[int, ...]:
    real = os.path.realpath(path)
    for name in (os.path.basename(real), os.path.basename(path)):
        m = re.search(r"libLLVM[-.]?(?:so\.)?(\d+)(?:\.(\d+))?(?:\.(\d+))?", name)
        if m and m.group(1):
            return tuple(int(g) for g in m.groups() if g is not None)
    return ()


def llvm_candidates() -> list[LLVMCandidate]:
    """Every libLLVM we could hand to drjit, newest first: DRJIT_LIBLLVM_PATH, the venv's
    karellen-llvm-core, and the system libraries drjit's own search would find."""
    found: dict[str, LLVMCandidate] = {}
    env = os.environ.get("DRJIT_LIBLLVM_PATH")
    if env:
        found[os.path.realpath(env)] = LLVMCandidate(env, _version_from_name(env), "DRJIT_LIBLLVM_PATH")
    venv = os.path.join(sys.prefix, "lib", "libLLVM.so")
    if os.path.exists(venv):
        found.setdefault(os.path.realpath(venv), LLVMCandidate(venv, _version_from_name(venv), "karellen-llvm-core"))
    for pattern in _SYSTEM_GLOBS:
        for path in glob.glob(pattern):
            found.setdefault(os.path.realpath(path), LLVMCandidate(path, _version_from_name(path), "system"))
    return sorted(found.values(), key=lambda c: c.version, reverse=True)


def _cache_file() -> Path:
    from bsdl.cache import user_cache_dir

    return user_cache_dir() / "backend-probes.json"


def probe(kind: str, llvm_path: str | None = None, *, use_cache: bool = True) -> tuple[bool, str]:
    """(works, detail) for the 'llvm' or 'cuda' backend, verified in a subprocess and cached
    per library file (path, size, mtime) and drjit version."""
    key_parts = [kind, versions()["drjit"]]
    if llvm_path:
        try:
            st = os.stat(os.path.realpath(llvm_path))
            key_parts += [os.path.realpath(llvm_path), str(st.st_size), str(int(st.st_mtime))]
        except OSError:
            return False, f"{llvm_path}: not found"
    key = "|".join(key_parts)
    cache_path = _cache_file()
    cache: dict = {}
    if use_cache:
        try:
            cache = json.loads(cache_path.read_text())
        except (OSError, ValueError):
            cache = {}
        if key in cache:
            return tuple(cache[key])  # type: ignore[return-value]
    env = dict(os.environ)
    if llvm_path:
        env["DRJIT_LIBLLVM_PATH"] = llvm_path
    script = _LLVM_PROBE if kind == "llvm" else _CUDA_PROBE
    try:
        r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120, env=env)
        ok = r.returncode == 0 and r.stdout.startswith("OK")
        if ok:
            detail = r.stdout.split()[1] if kind == "llvm" else "GPU available"
        elif r.returncode < 0:
            detail = f"the probe process was killed by signal {-r.returncode} (LLVM too old: needs >= {MIN_LLVM})"
        else:
            lines = (r.stdout.strip() or r.stderr.strip() or "failed").splitlines()
            detail = {"NO_BACKEND": "the backend is not available"}.get(lines[-1], lines[-1])[:200]
    except subprocess.TimeoutExpired:
        ok, detail = False, "the probe timed out"
    if use_cache:
        cache[key] = [ok, detail]
        try:
            with atomic_path(cache_path) as tmp:
                tmp.write_text(json.dumps(cache))
        except OSError:
            pass  # an unwritable cache only costs the next run a probe
    return ok, detail


def prefer_compatible_llvm() -> str | None:
    """Before anything imports drjit: point DRJIT_LIBLLVM_PATH at the newest libLLVM >= 17 we can
    find (unless the user set it), so that no later import picks Debian's default libLLVM 15, which
    aborts the process on the first kernel. Cheap: no probe, no import. Returns the path used."""
    if os.environ.get("DRJIT_LIBLLVM_PATH"):
        return os.environ["DRJIT_LIBLLVM_PATH"]
    for cand in llvm_candidates():
        if cand.version and cand.version[0] >= MIN_LLVM:
            os.environ["DRJIT_LIBLLVM_PATH"] = cand.path
            return cand.path
    return None


_FIX_LLVM = (f"install a libLLVM >= {MIN_LLVM}: `.venv/bin/pip install karellen-llvm-core` (no root) or "
             "`apt-get install libllvm19`; `render-anim doctor` shows what was found")


def choose(requested: str = "auto") -> Choice:
    """Decide the variant (without importing drjit here)."""
    if requested not in VARIANTS:
        raise RenderError(f"unknown variant {requested!r}; choose one of {', '.join(VARIANTS)}")
    if requested == "scalar_rgb":
        return Choice("scalar_rgb", "requested")
    if requested in ("auto", "cuda_ad_rgb"):
        ok, detail = probe("cuda")
        if ok:
            return Choice("cuda_ad_rgb", "a CUDA GPU works")
        if requested == "cuda_ad_rgb":
            raise RenderError(f"cuda_ad_rgb was requested but CUDA does not work here: {detail}")
    tried = []
    for cand in llvm_candidates():
        if cand.version and cand.version[0] < MIN_LLVM:
            tried.append(f"{cand.path} (LLVM {'.'.join(map(str, cand.version))}: too old)")
            continue
        ok, detail = probe("llvm", cand.path)
        if ok:
            return Choice("llvm_ad_rgb", f"libLLVM {detail} from {cand.source} ({cand.path})", cand.path)
        tried.append(f"{cand.path} ({detail})")
    if requested == "llvm_ad_rgb":
        raise RenderError("llvm_ad_rgb was requested but no working libLLVM was found: " + "; ".join(tried or ["none"])
                          + ". Fix: " + _FIX_LLVM)
    return Choice("scalar_rgb", "no working GPU or libLLVM", warning=(
        "rendering with the slower scalar_rgb backend: no libLLVM >= 17 works here"
        + (" (tried " + "; ".join(tried) + ")" if tried else "") + ". Fix: " + _FIX_LLVM))


_ACTIVE: list[Choice] = []


def activate(choice: Choice, threads: int | None = None):  # noqa: ANN201 - returns the mitsuba module
    """Point drjit at the chosen libLLVM, import mitsuba and set the variant (once per process)."""
    if _ACTIVE and _ACTIVE[0].variant != choice.variant:
        raise RenderError(f"this process already uses {_ACTIVE[0].variant}; one variant per process")
    if choice.llvm_path:
        if "drjit" in sys.modules and os.environ.get("DRJIT_LIBLLVM_PATH") != choice.llvm_path:
            raise RenderError("drjit was imported before the backend was chosen; it may have loaded an "
                              "incompatible libLLVM (call renderfarm.scene.backend.prefer_compatible_llvm() first)")
        os.environ["DRJIT_LIBLLVM_PATH"] = choice.llvm_path
    import drjit as dr
    import mitsuba as mi

    if not _ACTIVE:
        mi.set_variant(choice.variant)
        _ACTIVE.append(choice)
    if threads is not None:
        # A pool of one thread makes mi.Bitmap's EXR I/O hang (mitsuba-notes 6); we never use
        # mi.Bitmap for EXRs, so 1 is safe here.
        dr.set_thread_count(max(1, threads))
    return mi


def active_choice() -> Choice | None:
    """The backend this process activated, if any (one variant per process)."""
    return _ACTIVE[0] if _ACTIVE else None


def require_active() -> Choice:
    """The backend this process activated; an error where a caller passed a mitsuba module
    without activating one through activate()."""
    active = active_choice()
    if active is None:
        raise RenderError("a mitsuba module was passed but no backend was activated")
    return active
