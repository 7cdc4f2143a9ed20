"""POV-Ray 3.7 against render-anim on the swing, side by side in one run: seconds per frame and the
FLIP of each against a converged reference of its own renderer/integrator; render-anim's
configurations on a larger corpus scene too.

    .venv/bin/python bench/povray.py                            # the issue's run: 48 frames, 512x512
    .venv/bin/python bench/povray.py --frames 8 --size 256      # a quick look
    .venv/bin/python bench/povray.py --config "final=--quality final" \\
        --config "8 spp raw=--quality final --no-denoise"       # configurations of your own
    .venv/bin/python bench/povray.py --larger ../shared/corpus/bike/bike.bsdl3 --larger-frames 8

POV-Ray renders ../shared/peers/swing.pov with the command of ../shared/peers/README.md (adaptive
antialiasing, two threads), frame k of render-anim's `--frames 0:N/2:0.5` being POV clock 0.5 k.
render-anim renders through the real CLI with 2 workers (the default on 2 cores), the frames at
the same size (`--resolution`), the movie left out (POV-Ray writes PNGs only). Seconds per frame:
wall time of the whole command over the frames, start-up included, for both. The default
configurations are `final` and the whitted integrator at 1 and 4 spp; one that fails (the
whitted integrator before it exists: "no such option") is reported, not fatal.

FLIP: render-anim's frames are compared in linear HDR (HDR-FLIP, as bench/quality.py and the
golden reports) against a converged render of the same integrator (path: 1024 spp, whitted:
256 spp, no denoising, seed 4242); POV-Ray's PNGs in LDR (LDR-FLIP, its output is 8-bit) against
POV-Ray itself with every pixel supersampled 8 x 8 (+A0.0 +AM1 +R8). References are rendered once
and cached in bench/out/povray-ref/ (delete it after changing a renderer). Compared frames: 0,
0.5, 12 and 12.5 where rendered. Flicker: as bench/quality.py, the mean |difference| of the
consecutive frames 0 -> 0.5 (and 12 -> 12.5) over the pixels their references agree on.
"""

from __future__ import annotations

import argparse
import os
import re
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from bench.quality import SWING, render_cli  # noqa: E402

PEERS = ROOT.parent / "shared" / "peers"
POV_SCENE = PEERS / "swing.pov"
REF_ROOT = ROOT / "bench" / "out" / "povray-ref"
LARGER = ROOT.parent / "shared" / "corpus" / "bike" / "bike.bsdl3"
COMPARED = (0.0, 0.5, 12.0, 12.5)
PAIRS = ((0.0, 0.5), (12.0, 12.5))
REF_SPP = {"path": 1024, "whitted": 256}
REF_SEED = 4242
# POV-Ray as ../shared/peers/README.md runs it; the reference supersamples every pixel 8 x 8.
POV_OPTIONS = ["+FN", "-D", "-GA", "+WT2", "+A0.1", "+AM2", "+R3"]
POV_REF_OPTIONS = ["+FN", "-D", "-GA", "+WT2", "+A0.0", "+AM1", "+R8"]
DEFAULT_CONFIGS = ("final=--quality final", "whitted 1 spp=--integrator whitted --spp 1 --no-denoise",
                   "whitted 4 spp=--integrator whitted --spp 4 --no-denoise")


@dataclass
class Row:
    """One line of the table: what ran, its seconds per frame (one per repeat) and errors, or why
    it did not run."""

    name: str
    reference: str = ""
    seconds: list[float] = field(default_factory=list)  # per frame, one value per repeat
    flip: float | None = None
    flicker: float | None = None
    larger_seconds_per_frame: float | None = None
    larger_flip: float | None = None
    problem: str | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def seconds_per_frame(self) -> float | None:
        """The median over the repeats."""
        return float(np.median(self.seconds)) if self.seconds else None


def integrator_args(args: list[str]) -> tuple[str, list[str]]:
    """(integrator, the options that choose it) of a configuration's options: `--integrator X`,
    else whitted with `--compat booga` (it implies whitted), else the path tracer. The reference
    takes the same options, so that it differs only in samples."""
    chosen: list[str] = []
    integrator = "path"
    for i, a in enumerate(args):
        if a == "--compat" and i + 1 < len(args):
            chosen += args[i:i + 2]
            integrator = "whitted" if args[i + 1] == "booga" else integrator
    for i, a in enumerate(args):
        if a == "--integrator" and i + 1 < len(args):
            chosen += args[i:i + 2]
            integrator = args[i + 1]
        elif a.startswith("--integrator="):
            chosen.append(a)
            integrator = a.split("=", 1)[1]
    return integrator, chosen


def frame_spec(count: int) -> str:
    """render-anim's frames 0, 0.5, ... (count of them), POV clock 0.5 k."""
    return f"0:{count / 2!r}:0.5"


def _frame_exr(folder: Path, frame: float) -> Path:
    """Frame `frame`'s EXR in the render-anim output folder `folder` (named as its job says)."""
    from renderfarm.farm.jobfile import frame_file

    return frame_file(folder, frame)


def _short_error(stderr: str) -> str:
    """What a failed command said: its first "error:" line and the one after it (a failed frame's
    reason), else its last line."""
    lines = [ln.strip() for ln in stderr.splitlines() if ln.strip()]
    for i, line in enumerate(lines):
        if line.startswith("error:"):
            return " ".join(lines[i:i + 2])
    return lines[-1] if lines else "no message"


# ------------------------------------------------------------------------------------------- POV-Ray

def povray_exe() -> str | None:
    return shutil.which("povray")


def run_povray(folder: Path, count: int, size: int, options: list[str], subset: tuple[int, int] | None = None) -> float:
    """Render frames 0..count-1 of the swing (or the subset's first..last) into `folder`: the wall
    seconds. POV-Ray names them swing_pov_<k>.png with k zero-padded to the width of count - 1."""
    folder.mkdir(parents=True, exist_ok=True)
    shutil.copy(POV_SCENE, folder / POV_SCENE.name)
    last = max(count - 1, 0)
    cmd = ["povray", f"+I{POV_SCENE.name}", "+Oswing_pov_", f"+W{size}", f"+H{size}", "+KFI0", f"+KFF{last}",
           "+KI0", f"+KF{last / 2!r}", *options]
    if count == 1:
        cmd = [c for c in cmd if not c.startswith(("+KFI", "+KFF", "+KI", "+KF"))]  # a still, clock 0
    if subset is not None:
        cmd += [f"+SF{subset[0]}", f"+EF{subset[1]}"]
    t = time.perf_counter()
    r = subprocess.run(cmd, cwd=folder, capture_output=True, text=True)
    wall = time.perf_counter() - t
    if r.returncode != 0:
        raise RuntimeError(f"povray failed ({r.returncode}): {_short_error(r.stderr)}")
    return wall


def pov_png(folder: Path, k: int, count: int) -> Path:
    """The PNG of frame index k (POV-Ray pads the number to the width of the last one)."""
    if count == 1:
        return folder / "swing_pov_.png"
    return folder / f"swing_pov_{k:0{len(str(count - 1))}d}.png"


def read_png(path: Path) -> np.ndarray:
    """An 8-bit PNG as (H, W, 3) float32 in [0, 1], decoded by the bundled ffmpeg."""
    from renderfarm.io.movie import ffmpeg_exe

    info = subprocess.run([ffmpeg_exe(), "-hide_banner", "-i", str(path)], capture_output=True, text=True).stderr
    w, h = (int(x) for x in re.search(r"Video: .*?, (\d+)x(\d+)", info).groups())
    r = subprocess.run([ffmpeg_exe(), "-hide_banner", "-loglevel", "error", "-i", str(path), "-f", "rawvideo",
                        "-pix_fmt", "rgb24", "-"], capture_output=True, check=True)
    return np.frombuffer(r.stdout, np.uint8).reshape(h, w, 3).astype(np.float32) / 255.0


def povray_run(row: Row, count: int, size: int, compared: list[float], first: bool, ref_root: Path) -> None:
    """One timed POV-Ray run into `row`; the first also renders the references and the errors."""
    if povray_exe() is None:
        row.problem = "unavailable: povray not on PATH (apt-get install povray)"
        return
    refs = ref_root / f"povray-{size}"
    indices = [round(f * 2) for f in compared]
    root = Path(tempfile.mkdtemp(prefix="bench-pov-"))
    try:
        for k in indices if first else []:
            if not pov_png(refs, k, 48).exists():  # references are numbered as in a 48-frame run
                run_povray(refs, 48, size, POV_REF_OPTIONS, (k, k))
        row.seconds.append(run_povray(root, count, size, POV_OPTIONS) / count)
        if first:
            got = {f: read_png(pov_png(root, k, count)) for f, k in zip(compared, indices)}
            ref = {f: read_png(pov_png(refs, k, 48)) for f, k in zip(compared, indices)}
            row.flip = float(np.mean([ldr_flip(ref[f], got[f]) for f in compared]))
            row.flicker = flicker(got, ref, compared)
    except (RuntimeError, OSError, subprocess.CalledProcessError) as err:
        row.problem = f"failed: {err}"
    finally:
        shutil.rmtree(root, ignore_errors=True)


def ldr_flip(reference: np.ndarray, test: np.ndarray) -> float:
    import flip_evaluator

    return float(flip_evaluator.evaluate(np.ascontiguousarray(reference), np.ascontiguousarray(test), "LDR")[1])


# --------------------------------------------------------------------------------------- render-anim

def reference_frames(scene: Path, frames: list[float], size: int | None, integrator: str, chooser: list[str],
                     folder: Path) -> dict[float, np.ndarray]:
    """Converged frames (RGB) of `scene` for an integrator, rendered once through the CLI and
    cached (the manifest skips the current ones)."""
    from renderfarm.io.exr import read_exr

    spp = REF_SPP.get(integrator, 1024)
    folder = folder / f"{scene.stem}-{integrator}-{size or 'camera'}-{spp}"
    if not all((_frame_exr(folder, f)).exists() for f in frames):
        spec = ",".join(repr(f) for f in frames)
        print(f"rendering {scene.stem} references {spec} ({integrator}, {spp} spp, once) ...", flush=True)
        sized = ["--resolution", f"{size}x{size}"] if size else []
        r = subprocess.run([sys.executable, "-m", "renderfarm.cli", str(scene), "--frames", spec, *sized,
                            "--spp", str(spp), "--no-denoise", "--workers", "1", "--threads", "2", "--seed",
                            str(REF_SEED), "--out", str(folder), "--no-movie", "--quiet", *chooser],
                           cwd=ROOT, capture_output=True, text=True)
        if r.returncode != 0:
            raise RuntimeError(_short_error(r.stderr))
    return {f: read_exr(_frame_exr(folder, f))[0][..., :3] for f in frames}


def hdr_flip(reference: np.ndarray, test: np.ndarray) -> float:
    from renderfarm.checks.golden import perceptual_error

    return float(perceptual_error(reference, test)[1])


def flicker(frames: dict[float, np.ndarray], refs: dict[float, np.ndarray], compared: list[float]) -> float | None:
    """Mean |frame 1 - frame 0| over the pixels whose references agree (static ones), of each pair."""
    values = []
    for f0, f1 in PAIRS:
        if f0 in compared and f1 in compared:
            static = np.all(np.abs(refs[f0] - refs[f1]) < 0.02, axis=2)
            values.append(float(np.abs(frames[f1] - frames[f0])[static].mean()))
    return float(np.mean(values)) if values else None


def ours_run(row: Row, args: list[str], count: int, size: int, compared: list[float], larger: Path | None,
             larger_frames: int, first: bool, ref_root: Path) -> None:
    """One timed render-anim run of a configuration into `row`; the first also renders the
    references (a configuration whose reference fails is unavailable), the errors and the
    larger scene."""
    from renderfarm.io.exr import read_exr

    integrator, chooser = integrator_args(args)
    row.reference = f"{integrator} {REF_SPP.get(integrator, 1024)} spp"
    refs: dict[float, np.ndarray] = {}
    if first:
        try:
            refs = reference_frames(SWING, compared, size, integrator, chooser, ref_root)
        except RuntimeError as err:
            row.problem = f"unavailable: the {integrator} reference did not render ({err})"
            return
    try:
        wall, done, out, root = render_cli(SWING, frame_spec(count), ["--resolution", f"{size}x{size}", *args])
    except subprocess.CalledProcessError as err:
        if first:
            row.problem = f"unavailable: {_short_error(err.stderr or '')}"
        else:  # it ran before: this repeat's failure is noted, its earlier timings stand
            row.notes.append(f"a later repeat failed: {_short_error(err.stderr or '')}")
        return
    try:
        row.seconds.append(wall / max(done, 1))
        if first:
            got = {f: read_exr(_frame_exr(out, f))[0][..., :3] for f in compared}
            header = read_exr(_frame_exr(out, compared[0]))[1]
            row.notes.append(f"{header.get('spp')} spp, depth {header.get('max_depth')}, "
                             + (f"denoised ({header.get('denoise_quality')})" if header.get("denoised") else "raw"))
            row.flip = float(np.mean([hdr_flip(refs[f], got[f]) for f in compared]))
            row.flicker = flicker(got, refs, compared)
    finally:
        shutil.rmtree(root, ignore_errors=True)
    if first and larger is not None:
        try:
            lref = reference_frames(larger, [0.0], None, integrator, chooser, ref_root)
            lwall, ldone, lout, lroot = render_cli(larger, f"0:{larger_frames}", args)
            try:
                row.larger_seconds_per_frame = lwall / max(ldone, 1)
                row.larger_flip = hdr_flip(lref[0.0], read_exr(_frame_exr(lout, 0.0))[0][..., :3])
            finally:
                shutil.rmtree(lroot, ignore_errors=True)
        except (RuntimeError, subprocess.CalledProcessError) as err:
            row.notes.append(f"{larger.name}: {_short_error(getattr(err, 'stderr', None) or str(err))}")


# ---------------------------------------------------------------------------------------------- main

def parse_config(text: str) -> tuple[str, list[str]]:
    """NAME=OPTIONS (render-anim options, shell-quoted) -> (name, options)."""
    name, sep, options = text.partition("=")
    if not sep or not name.strip():
        raise argparse.ArgumentTypeError(f"expected NAME=OPTIONS, got {text!r}")
    return name.strip(), shlex.split(options)


def _cell(value: float | None, digits: int) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def print_table(rows: list[Row], count: int, size: int, larger: Path | None, larger_frames: int,
                load: tuple[float, float]) -> None:
    pov = next((r.seconds_per_frame for r in rows if r.name.startswith("POV-Ray")), None)
    repeats = max((len(r.seconds) for r in rows), default=0)
    print(f"\nswing, {count} frames at {size}x{size}, one run, median of {repeats} interleaved repeat(s); "
          f"load average {load[0]:.1f} before, {load[1]:.1f} after; larger scene: "
          + (f"{larger.name}, {larger_frames} frames at its camera's resolution (first repeat)" if larger else "none"))
    print("| configuration | reference | s/frame | vs POV-Ray | FLIP | flicker | "
          + (f"{larger.stem} s/frame | {larger.stem} FLIP | " if larger else "") + "notes |")
    print("|---|---|---|---|---|---|" + ("---|---|" if larger else "") + "---|")
    for r in rows:
        ratio = None if pov is None or r.seconds_per_frame is None else r.seconds_per_frame / pov
        spread = f" ({min(r.seconds):.3f}-{max(r.seconds):.3f})" if len(r.seconds) > 1 else ""
        notes = "; ".join(([r.problem] if r.problem else []) + r.notes)
        extra = f" {_cell(r.larger_seconds_per_frame, 3)} | {_cell(r.larger_flip, 4)} |" if larger else ""
        print(f"| {r.name} | {r.reference} | {_cell(r.seconds_per_frame, 3)}{spread} | "
              f"{'-' if ratio is None else f'{ratio:.2f}x'} | {_cell(r.flip, 4)} | {_cell(r.flicker, 4)} |{extra} "
              f"{notes} |", flush=True)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=48, help="frames 0, 0.5, ... (default 48, the issue's run)")
    ap.add_argument("--size", type=int, default=512, help="square frame size (default 512)")
    ap.add_argument("--config", action="append", type=parse_config, metavar="NAME=OPTIONS",
                    help="a render-anim configuration (repeatable; default: " + "; ".join(DEFAULT_CONFIGS) + ")")
    ap.add_argument("--repeats", type=int, default=1, help="timed runs of each, interleaved (the median is shown)")
    ap.add_argument("--larger", type=Path, default=LARGER, help="a larger corpus scene for render-anim's configurations")
    ap.add_argument("--larger-frames", type=int, default=8)
    ap.add_argument("--no-larger", action="store_true", help="skip the larger scene")
    ap.add_argument("--no-povray", action="store_true", help="skip POV-Ray (its timing is then not in this run)")
    ap.add_argument("--ref-dir", type=Path, default=REF_ROOT, help=f"the references' cache (default {REF_ROOT})")
    args = ap.parse_args(argv)
    if args.frames < 1 or args.size < 8 or args.repeats < 1:
        ap.error("--frames and --repeats must be at least 1, --size at least 8")
    configs = args.config or [parse_config(c) for c in DEFAULT_CONFIGS]
    compared = [f for f in COMPARED if f * 2 < args.frames]
    larger = None if args.no_larger else args.larger
    pov = None if args.no_povray else Row("POV-Ray 3.7 (+A0.1 +AM2 +R3, 2 threads)", "8x8 supersampled")
    ours = [(Row(name), options) for name, options in configs]
    load_before = os.getloadavg()[0]
    # Round robin: load drift on a shared machine hits every configuration alike.
    for repeat in range(args.repeats):
        first = repeat == 0
        if pov is not None and pov.problem is None:
            povray_run(pov, args.frames, args.size, compared, first, args.ref_dir)
            print(f"POV-Ray: {_cell(pov.seconds[-1] if pov.seconds else None, 3)} s/frame {pov.problem or ''}",
                  flush=True)
        for row, options in ours:
            if row.problem is None:
                ours_run(row, options, args.frames, args.size, compared, larger, args.larger_frames, first,
                         args.ref_dir)
                print(f"{row.name}: {_cell(row.seconds[-1] if row.seconds else None, 3)} s/frame "
                      f"{row.problem or ''}", flush=True)
    rows = ([pov] if pov is not None else []) + [row for row, _ in ours]
    print_table(rows, args.frames, args.size, larger, args.larger_frames, (load_before, os.getloadavg()[0]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
