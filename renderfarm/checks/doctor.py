"""`render-anim doctor`: tries each tool the main job (render the demo: parse, render with a
Mitsuba variant, encode the movie) and its options need, and says what works, what does not and
the fix. Each tool is *run*, not just found: ffmpeg encodes two tiny frames, each variant (scalar,
llvm with every libLLVM candidate, cuda) renders a pixel, the denoiser denoises a tile, the C
preprocessor preprocesses, the demo scene parses.

The variants and the denoiser run in subprocesses of their own: drjit aborts the whole process on
an incompatible libLLVM (backend.py), one process loads one variant, and OIDN may abort on a CPU it
does not support."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from renderfarm.errors import RenderError
from renderfarm.scene import backend

SUBPROCESS_TIMEOUT = 180  # seconds: a first JIT compile on a loaded machine takes tens of seconds
DEMO_SCENE = Path(__file__).resolve().parents[2] / "scenes" / "swing.bsdl3"
# Where there is no source checkout (an installed wheel has no scenes/): a scene of each kind of
# thing the parser must handle (preprocessor, camera, light, object, animation).
_SMALL_SCENE = """#define R 1
using 3D;
camera { perspective { eye [0,-12,3]; lookat [0,0,1]; resolution (16, 16); } background [.2,.2,.3]; }
pointLight (1, [1,1,1]) { position [5,-10,10]; }
move { action (0, 8) { direction ([4,0,0]); } sphere (R, [-2,0,1]) { matte { diffuse [.8,.2,.2]; } } }
"""

# Renders a 2x2 image of a sphere under a constant sky with the variant in argv[1] and prints
# "OK <mean>": loading the variant's plugins, building a scene and tracing rays all work.
_RENDER_PIXEL = """
import sys
import mitsuba as mi
mi.set_variant(sys.argv[1])
scene = mi.load_dict({
    "type": "scene", "integrator": {"type": "path", "max_depth": 3},
    "sensor": {"type": "perspective", "to_world": mi.ScalarTransform4f().look_at([0, 0, -4], [0, 0, 0], [0, 1, 0]),
               "film": {"type": "hdrfilm", "width": 2, "height": 2},
               "sampler": {"type": "independent", "sample_count": 4}},
    "sky": {"type": "constant"}, "ball": {"type": "sphere", "bsdf": {"type": "diffuse"}},
})
import numpy as np
image = np.array(mi.render(scene))
if not (np.isfinite(image).all() and image.mean() > 0):
    print("the rendered pixels are not finite and positive:", image.ravel()[:4]); raise SystemExit(4)
print("OK", f"{image.mean():.3f}")
"""

# Denoises a noisy 16x16 tile with the project's Denoiser (pyoidn, OIDN's CPU device).
_DENOISE_TILE = """
import numpy as np
from renderfarm.frame.denoise import Denoiser, check_available
pyoidn = check_available()
if not pyoidn.Device.is_cpu_available():
    print("OIDN does not support this CPU (it needs SSE4.1)"); raise SystemExit(4)
rng = np.random.default_rng(1)
color = (0.5 + rng.normal(0, 0.2, (16, 16, 3))).astype(np.float32)
albedo = np.full((16, 16, 3), 0.5, np.float32)
normal = np.zeros((16, 16, 3), np.float32); normal[..., 2] = 1
with Denoiser(quality="fast", num_threads=1) as d:
    out = d.denoise(color, albedo, normal)
if not (np.isfinite(out).all() and out.std() < color.std()):
    print("the denoised tile is not smoother than its input"); raise SystemExit(4)
print("OK", f"noise {color.std():.3f} -> {out.std():.3f}")
"""

_FIX_FFMPEG = ("unset IMAGEIO_FFMPEG_EXE or point it at a working ffmpeg; or reinstall the bundled one: "
               "pip install --force-reinstall imageio-ffmpeg")


@dataclass(slots=True)
class Check:
    """One tool tried: `ok`, what was seen (`detail`), what to do when it failed (`fix`) and whether
    the main job needs it (`required`: its failure makes `doctor` exit 1)."""

    name: str
    ok: bool
    detail: str
    fix: str | None = None
    required: bool = False
    note: str | None = None  # why a failure is not fatal, or other context


@dataclass(slots=True)
class Diagnosis:
    """Every check, the variant `--variant auto` picks, and whether the main job can run."""

    checks: list[Check]
    auto_variant: str | None
    auto_reason: str
    can_run: bool

    def to_json(self) -> dict[str, Any]:
        """The diagnosis as plain data (`doctor --json`)."""
        return {"ok": self.can_run, "auto_variant": self.auto_variant, "auto_reason": self.auto_reason,
                "checks": [asdict(c) for c in self.checks]}


def _run_python(code: str, *args: str, env: dict[str, str] | None = None) -> tuple[bool, str]:
    """Run `code` in a fresh interpreter: (printed "OK ...", the rest of that line, or why not)."""
    try:
        r = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True,
                           timeout=SUBPROCESS_TIMEOUT, env=env, stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired:
        return False, f"did not finish in {SUBPROCESS_TIMEOUT} s"
    except OSError as exc:
        return False, f"cannot start {sys.executable}: {exc}"
    last = (r.stdout.strip().splitlines() or [""])[-1]
    if r.returncode == 0 and last.startswith("OK"):
        return True, last[2:].strip()
    if r.returncode < 0:
        return False, f"the process was killed by signal {-r.returncode}"
    lines = (r.stdout.strip() or r.stderr.strip() or f"exit status {r.returncode}").splitlines()
    return False, lines[-1][:300]


def check_ffmpeg() -> Check:
    """ffmpeg (imageio-ffmpeg's, or IMAGEIO_FFMPEG_EXE) runs and encodes two 16x16 frames into an
    H.264 mp4, as the movie does."""
    from renderfarm.io.movie import MovieError, ffmpeg_exe

    name = "ffmpeg"
    try:
        exe = ffmpeg_exe()
    except MovieError as err:
        return Check(name, False, str(err), _FIX_FFMPEG, required=True)
    where = f"{exe} (IMAGEIO_FFMPEG_EXE)" if os.environ.get("IMAGEIO_FFMPEG_EXE") else exe
    try:
        r = subprocess.run([exe, "-version"], capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return Check(name, False, f"{where} does not run: {exc}", _FIX_FFMPEG, required=True)
    if r.returncode != 0 or not r.stdout.startswith("ffmpeg"):
        return Check(name, False, f"{where} -version failed (exit status {r.returncode})", _FIX_FFMPEG, required=True)
    version = r.stdout.split("\n", 1)[0].split(" Copyright")[0]
    with tempfile.TemporaryDirectory(prefix="render-anim-doctor-") as tmp:
        out = Path(tmp) / "test.mp4"
        frames = bytes(range(256)) * 3 + bytes(range(255, -1, -1)) * 3  # two 16x16 RGB frames
        cmd = [exe, "-hide_banner", "-nostats", "-y", "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", "16x16",
               "-r", "24", "-i", "-", "-c:v", "libx264", "-pix_fmt", "yuv420p", "-f", "mp4", str(out)]
        try:
            r = subprocess.run(cmd, input=frames, capture_output=True, timeout=120)
        except (OSError, subprocess.TimeoutExpired) as exc:
            return Check(name, False, f"{where} ({version}) cannot encode: {exc}", _FIX_FFMPEG, required=True)
        if r.returncode != 0 or not out.is_file() or out.stat().st_size == 0:
            tail = (r.stderr.decode(errors="replace").strip().splitlines() or ["no output"])[-1]
            return Check(name, False, f"{where} ({version}) cannot encode an H.264 mp4: {tail}", _FIX_FFMPEG,
                         required=True)
    return Check(name, True, f"{where}: {version}; encoded 2 frames into an H.264 mp4", required=True)


def _variant_env(llvm_path: str | None) -> dict[str, str]:
    env = dict(os.environ)
    if llvm_path:
        env["DRJIT_LIBLLVM_PATH"] = llvm_path
    return env


def check_variants() -> list[Check]:
    """scalar_rgb, llvm_ad_rgb with each libLLVM candidate (one older than backend.MIN_LLVM is
    not started: it aborts on the first kernel) and cuda_ad_rgb, each rendering a pixel in a
    subprocess of its own, in parallel."""
    candidates = backend.llvm_candidates()
    # As a render does (backend.prefer_compatible_llvm, without changing this process's environment):
    # the newest usable libLLVM, also for the scalar and cuda runs, which must not load libLLVM 15.
    best = os.environ.get("DRJIT_LIBLLVM_PATH") or next(
        (c.path for c in candidates if c.version and c.version[0] >= backend.MIN_LLVM), None)
    jobs: list[tuple[str, str, str | None]] = [("scalar_rgb", "scalar_rgb", best)]
    checks: dict[str, Check] = {}
    for cand in candidates:
        version = ".".join(map(str, cand.version)) or "version unknown"
        name = f"llvm_ad_rgb with {cand.path} [{cand.source}, LLVM {version}]"
        if cand.version and cand.version[0] < backend.MIN_LLVM:
            checks[name] = Check(name, False, f"too old: drjit needs libLLVM >= {backend.MIN_LLVM}", note="not used")
        else:
            jobs.append((name, "llvm_ad_rgb", cand.path))
    jobs.append(("cuda_ad_rgb", "cuda_ad_rgb", best))
    with ThreadPoolExecutor(max_workers=4) as pool:
        results = list(pool.map(lambda j: _run_python(_RENDER_PIXEL, j[1], env=_variant_env(j[2])), jobs))
    for (name, variant, _), (ok, detail) in zip(jobs, results):
        if ok:
            checks[name] = Check(name, True, f"rendered a pixel (mean {detail})")
        elif variant == "cuda_ad_rgb":
            checks[name] = Check(name, False, f"not available: {detail}", "a CUDA GPU with a recent NVIDIA driver",
                                 note="not fatal: renders use the CPU")
        elif variant == "llvm_ad_rgb":
            checks[name] = Check(name, False, f"does not render: {detail}", backend._FIX_LLVM,
                                 note="not fatal while another variant works")
        else:
            checks[name] = Check(name, False, f"does not render: {detail}",
                                 "reinstall Mitsuba: .venv/bin/pip install --force-reinstall mitsuba drjit")
    llvm = [c for n, c in checks.items() if n.startswith("llvm")]
    if not any(c.ok for c in llvm):
        llvm.append(Check("llvm_ad_rgb", False, f"no libLLVM >= {backend.MIN_LLVM} renders"
                          + ("" if llvm else " (none found)"), backend._FIX_LLVM,
                          note="not fatal: renders use scalar_rgb, several times slower"))
    return [checks["scalar_rgb"], *llvm, checks["cuda_ad_rgb"]]


def check_denoiser() -> Check:
    """Open Image Denoise (pyoidn) denoises a 16x16 tile with the project's Denoiser."""
    ok, detail = _run_python(_DENOISE_TILE)
    if ok:
        return Check("denoiser", True, f"Open Image Denoise denoised a 16x16 tile ({detail})")
    return Check("denoiser", False, detail, "pip install pyoidn; or render with --no-denoise",
                 note="not fatal: frames render without denoising (--no-denoise)")


def check_preprocessor() -> Check:
    """The C preprocessor a scene goes through: GNU cpp (RENDER_ANIM_CPP, else cpp on PATH) runs
    and expands a macro; without one, pcpp (slower) takes over."""
    from bsdl.preprocess import find_cpp

    name = "C preprocessor"
    cpp = find_cpp()
    if cpp is None:
        return Check(name, True, "GNU cpp not found: pcpp is used (slower)", "apt-get install cpp",
                     note="not needed: pcpp preprocesses the same scenes")
    try:
        r = subprocess.run([cpp, "-x", "c", "-P", "-"], input="#define R 42\nsphere(R)\n", capture_output=True,
                           text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired) as exc:
        r, detail = None, str(exc)
    else:
        detail = (r.stderr.strip().splitlines() or [f"exit status {r.returncode}"])[-1]
    if r is not None and r.returncode == 0 and "sphere(42)" in r.stdout:
        return Check(name, True, f"{cpp} (GNU cpp) expands macros")
    return Check(name, False, f"{cpp} does not run: {detail}",
                 "apt-get install cpp, or RENDER_ANIM_CPP= (empty) to use pcpp, or --preprocessor pcpp")


def check_demo_scene() -> Check:
    """The demo scene (scenes/swing.bsdl3, else a small scene) parses with the default preprocessor."""
    import bsdl

    with tempfile.TemporaryDirectory(prefix="render-anim-doctor-") as tmp:
        path = DEMO_SCENE
        if not path.is_file():
            path = Path(tmp) / "small.bsdl3"
            path.write_text(_SMALL_SCENE)
        try:
            scene = bsdl.parse(str(path), cache=False)
        except bsdl.BSDLError as err:
            return Check("demo scene", False, f"{path} does not parse: {err.message}",
                         "see the C preprocessor check; --preprocessor pcpp", required=True)
        except (OSError, RecursionError) as exc:
            return Check("demo scene", False, f"{path} cannot be read: {exc}", required=True)
    shown = DEMO_SCENE.name if path == DEMO_SCENE else "a small scene"
    return Check("demo scene", True, f"{shown} parses ({len(scene.objects)} objects)", required=True)


def diagnose() -> Diagnosis:
    """Run every check (the slow ones in parallel) and decide whether the main job can run: the
    demo parses, the variant --variant auto picks renders, ffmpeg encodes."""
    with ThreadPoolExecutor(max_workers=3) as pool:
        variants = pool.submit(check_variants)
        denoiser = pool.submit(check_denoiser)
        ffmpeg = pool.submit(check_ffmpeg)
        scene, cpp = check_demo_scene(), check_preprocessor()
        checks = [ffmpeg.result(), *variants.result(), denoiser.result(), cpp, scene]
    try:
        choice = backend.choose("auto")
        auto, reason = choice.variant, choice.reason
    except RenderError as err:
        auto, reason = None, str(err)
    by_variant = {c.name: c for c in checks}
    if auto == "llvm_ad_rgb":
        picked = next((c for c in checks if c.name.startswith("llvm_ad_rgb with " + (choice.llvm_path or "?"))), None)
    else:
        picked = by_variant.get(auto or "")
    if picked is not None:
        picked.required = True
        picked.note = "used by --variant auto"
    else:
        checks.append(Check("variant", False, f"--variant auto finds none: {reason}", backend._FIX_LLVM, True))
    can_run = all(c.ok for c in checks if c.required)
    return Diagnosis(checks, auto, reason, can_run)


def format_diagnosis(d: Diagnosis) -> list[str]:
    """The lines `doctor` prints: one per check (ok or FAILED, what was seen, the fix), the variant
    --variant auto picks, and the verdict."""
    lines = []
    for c in d.checks:
        lines.append(f"{'ok' if c.ok else 'FAILED':6}  {c.name}: {c.detail}" + (f" ({c.note})" if c.note else ""))
        if not c.ok and c.fix:
            lines.append(f"        fix: {c.fix}")
    lines.append(f"variant for --variant auto: {d.auto_variant or 'none'} ({d.auto_reason})")
    failed = [c.name for c in d.checks if c.required and not c.ok]
    if d.can_run:
        optional = sum(not c.ok for c in d.checks)
        lines.append("the main job can run" + (f" ({optional} optional check(s) failed: not fatal)" if optional else ""))
    else:
        lines.append("the main job cannot run: " + (f"{', '.join(failed)} failed" if failed else "no variant renders"))
    return lines
