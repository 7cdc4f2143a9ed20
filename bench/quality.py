"""Quality against time: each `--quality` preset on the swing (48 frames, 512x512) through the real
CLI and farm, seconds per frame, and the error against a converged reference (HDR-FLIP mean and
PSNR), plus the flicker of consecutive frames over the static pixels; the time per frame of each
preset on a larger corpus scene too.

    .venv/bin/python bench/quality.py                 # the preset table (README)
    .venv/bin/python bench/quality.py --explore       # candidate settings, rendered in-process
    .venv/bin/python bench/quality.py --explore final # candidates for issue 15's `final` (aux spp too)
    .venv/bin/python bench/quality.py --frame-costs   # a worker's whole frame, raw against denoised

References: 1024 spp, no denoising, frames 0, 0.5, 12 and 12.5, cached in bench/out/quality-ref/
(delete the folder after changing the renderer). Lower-resolution presets are upsampled
(bilinear) to 512x512 before they are compared, which is what a viewer of the preview sees.
Flicker: the mean absolute difference between the consecutive frames 0 -> 0.5 and 12 -> 12.5 over
the pixels whose references do not change between them (static background and scenery), in
linear units, and as a ratio to the reference pair's own difference there (its noise floor).
"""

from __future__ import annotations

import argparse
import math
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
SWING = ROOT / "scenes" / "swing.bsdl3"
LARGER = ROOT.parent / "shared" / "corpus" / "animation" / "windmill.bsdl3"
REF_DIR = ROOT / "bench" / "out" / "quality-ref"
REF_FRAMES = (0.0, 0.5, 12.0, 12.5)
PAIRS = ((0.0, 0.5), (12.0, 12.5))
SIZE = 512
REF_SPP = 1024


def references() -> dict[float, np.ndarray]:
    """The converged frames (RGB), rendered once and cached."""
    from renderfarm.io.exr import read_exr

    missing = [f for f in REF_FRAMES if not (_frame_exr(REF_DIR, f)).exists()]
    if missing:
        spec = ",".join(repr(f) for f in missing)
        print(f"rendering references {spec} at {REF_SPP} spp (once) ...", flush=True)
        subprocess.run([sys.executable, "-m", "renderfarm.cli", str(SWING), "--frames", spec, "--resolution",
                        f"{SIZE}x{SIZE}", "--spp", str(REF_SPP), "--no-denoise", "--workers", "1", "--threads", "2",
                        "--seed", "4242", "--out", str(REF_DIR), "--no-movie", "--quiet"], check=True, cwd=ROOT)
    return {f: read_exr(_frame_exr(REF_DIR, f))[0][..., :3] for f in REF_FRAMES}


def _frame_exr(folder: Path, frame: float) -> Path:
    """Frame `frame`'s EXR in the render-anim output folder `folder` (named as its job says)."""
    from renderfarm.farm.jobfile import frame_file

    return frame_file(folder, frame)


def upsample(image: np.ndarray, size: int) -> np.ndarray:
    """Bilinear resampling of an (h, w, C) image to (size, size, C), pixel centres aligned."""
    h, w = image.shape[:2]
    if (h, w) == (size, size):
        return image

    def axis(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        x = np.clip((np.arange(size) + 0.5) * n / size - 0.5, 0, n - 1)
        i0 = np.floor(x).astype(int)
        return i0, np.minimum(i0 + 1, n - 1), (x - i0)

    y0, y1, ty = axis(h)
    x0, x1, tx = axis(w)
    rows = image[y0] * (1 - ty)[:, None, None] + image[y1] * ty[:, None, None]
    return (rows[:, x0] * (1 - tx)[None, :, None] + rows[:, x1] * tx[None, :, None]).astype(np.float32)


def errors(frames: dict[float, np.ndarray], refs: dict[float, np.ndarray]) -> dict[str, float]:
    """FLIP mean and PSNR (display sRGB, clipped) against the references, and the flicker."""
    from renderfarm.checks.golden import perceptual_error
    from renderfarm.io.tonemap import to_srgb8

    flips, psnrs = [], []
    for f, ref in refs.items():
        img = upsample(frames[f], SIZE)
        flips.append(perceptual_error(ref, img)[1])
        a, b = to_srgb8(ref).astype(np.float64), to_srgb8(img).astype(np.float64)
        psnrs.append(10 * math.log10(255.0**2 / max(np.mean((a - b) ** 2), 1e-12)))
    flicker, floor = [], []
    for f0, f1 in PAIRS:
        static = np.all(np.abs(refs[f0] - refs[f1]) < 0.02, axis=2)  # noise floor of the 1024-spp pair
        d = np.abs(upsample(frames[f1], SIZE) - upsample(frames[f0], SIZE))[static]
        flicker.append(float(d.mean()))
        floor.append(float(np.abs(refs[f1] - refs[f0])[static].mean()))
    return {"flip": float(np.mean(flips)), "psnr": float(np.mean(psnrs)), "flicker": float(np.mean(flicker)),
            "flicker_floor": float(np.mean(floor))}


def _raw_composited(path: Path) -> np.ndarray:
    """The undenoised frame a denoised EXR keeps, with its background composited (RGB)."""
    from renderfarm.frame.compositing import composite_background
    from renderfarm.io.exr import background_of, read_exr

    raw, header = read_exr(path, "raw")
    composite_background(raw, background_of(header, path))
    return raw[..., :3]


def render_cli(scene: Path, frames: str, extra: list[str], workers: int = 2) -> tuple[float, int, Path, Path]:
    """(wall s, frames rendered, output folder, temporary root) of one real CLI run."""
    root = Path(tempfile.mkdtemp(prefix="quality-"))
    out = root / "out"
    t = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "renderfarm.cli", str(scene), "--frames", frames, "--out", str(out),
                        "--workers", str(workers), "--no-movie", "--log-json", *extra], capture_output=True,
                       text=True, cwd=ROOT, check=True)
    wall = time.perf_counter() - t
    done = sum(1 for line in r.stdout.splitlines() if line.startswith('{"event": "frame"'))
    return wall, done, out, root


def presets_table(frames: int, larger_frames: int) -> None:
    import shutil

    from renderfarm.frame.quality import PRESETS
    from renderfarm.io.exr import read_exr

    refs = references()
    print(f"swing, {frames} frames (0:{frames / 2:g}:0.5), 2 workers, camera resolution {SIZE}x{SIZE}; "
          f"{Path(LARGER).name}: {larger_frames} frames")
    print(f"{'preset':<8} {'size':>9} {'spp':>4} {'depth':>5} {'denoise':>7} {'s/frame':>8} {'FLIP':>7} {'PSNR':>6} "
          f"{'flicker':>8} {'raw FLIP':>8} {'raw flicker':>11} {'larger s/frame':>14}")
    for name, p in PRESETS.items():
        spec = f"0:{frames / 2!r}:0.5"
        wall, done, out, root = render_cli(SWING, spec, ["--quality", name])
        got = {f: read_exr(_frame_exr(out, f))[0][..., :3] for f in REF_FRAMES}
        e = errors(got, refs)
        raw = errors({f: _raw_composited(_frame_exr(out, f)) for f in REF_FRAMES}, refs) if p.denoise else e
        shutil.rmtree(root)
        lwall, ldone, _, lroot = render_cli(LARGER, f"0:{larger_frames}", ["--quality", name])
        shutil.rmtree(lroot)
        size = round(SIZE * p.resolution_scale)
        print(f"{name:<8} {f'{size}x{size}':>9} {p.spp:4d} {p.max_depth:5d} {p.denoise_quality if p.denoise else '-':>7} {wall / done:8.3f} "
              f"{e['flip']:7.4f} {e['psnr']:6.2f} {e['flicker']:8.4f} {raw['flip']:8.4f} {raw['flicker']:11.4f} "
              f"{lwall / ldone:14.3f}", flush=True)
    print(f"reference pair's own flicker over the static pixels: {e['flicker_floor']:.4f}")


# (spp, resolution scale, max depth, denoise: None or OIDN's model, aux-pass samples cap)
CANDIDATES = {
    "presets": [(spp, 1.0, 6, dn, 4) for spp in (4, 8, 12, 16, 24, 32) for dn in (None, "high", "fast")]
    + [(8, 1.0, 4, "fast", 4), (16, 1.0, 4, None, 4)]
    + [(spp, 0.5, 4, dn, 4) for spp in (4, 8) for dn in (None, "fast")]
    + [(spp, 0.25, 3, dn, 4) for spp in (1, 2, 4) for dn in (None, "fast")],
    # Issue 15: a clean final frame in less time than POV-Ray's. Cheaper denoising (the aux pass
    # at 1 sample, fewer colour samples), shallower paths, and no denoising at all.
    "final": [(spp, 1.0, 6, None, 4) for spp in (2, 4, 6, 8, 12, 16)]
    + [(8, 1.0, 6, "fast", aux) for aux in (4, 2, 1)]
    + [(spp, 1.0, 6, "fast", 1) for spp in (1, 2, 4)]
    + [(8, 1.0, depth, None, 4) for depth in (2, 3, 4)] + [(4, 1.0, 3, "fast", 1), (8, 1.0, 3, "fast", 1)],
}


def explore(threads: int, which: str = "presets") -> None:
    """Candidate settings rendered in this process (threads like one farm worker): per-frame
    render + denoise seconds and the errors, to choose the presets from."""
    from bsdl.parser import parse
    from bsdl.pose import pose
    from renderfarm.frame import denoise
    from renderfarm.frame.render import frame_seed, render_posed
    from renderfarm.scene import backend
    from renderfarm.scene.translate import RenderSettings

    refs = references()
    mi = backend.activate(backend.choose("auto"), threads)
    scene = parse(SWING)
    print(f"explore: swing at {SIZE}x{SIZE} x scale, {threads} render thread(s), per-frame seconds in process")
    print(f"{'spp':>4} {'scale':>5} {'depth':>5} {'denoise':>7} {'aux':>4} {'s/frame':>8} {'FLIP':>7} {'PSNR':>6} "
          f"{'flicker':>8}   (aux: the albedo/normal pass's samples, min(spp, aux))")
    default_aux = denoise.AUX_SPP
    for spp, scale, depth, dn, aux in CANDIDATES[which]:
        denoise.AUX_SPP = aux  # aux_spp() reads it on each call
        settings = RenderSettings(spp=spp, max_depth=depth, resolution_scale=scale, denoise=dn is not None,
                                  denoise_quality=dn or "high")
        got, times = {}, []
        for f in REF_FRAMES:
            posed = pose(scene, f)
            t = time.perf_counter()
            got[f] = render_posed(posed, replace(settings, seed=frame_seed(SWING.stem, f)), mi).image[..., :3]
            times.append(time.perf_counter() - t)
        e = errors(got, refs)
        print(f"{spp:4d} {scale:5.2f} {depth:5d} {dn or '-':>7} {min(spp, aux) if dn else '-':>4} "
              f"{np.median(times):8.3f} {e['flip']:7.4f} {e['psnr']:6.2f} {e['flicker']:8.4f}", flush=True)
    denoise.AUX_SPP = default_aux


def frame_costs(threads: int, frames: int = 6) -> None:
    """A farm worker's whole frame (render_frame: pose, render, denoising, the EXR written and
    fsynced) at 512x512, 8 spp, depth 6, raw and denoised alternately, with the EXR write timed
    on its own: what denoising adds to a frame beyond the in-process render of --explore."""
    from bsdl.parser import parse
    from renderfarm.frame import render
    from renderfarm.scene import backend
    from renderfarm.scene.translate import RenderSettings

    mi = backend.activate(backend.choose("auto"), threads)
    scene = parse(SWING)
    writes: list[float] = []
    write_exr = render.write_exr

    def timed_write(*args, **kwargs) -> None:  # noqa: ANN002, ANN003 - write_exr's own
        t = time.perf_counter()
        write_exr(*args, **kwargs)
        writes.append(time.perf_counter() - t)

    render.write_exr = timed_write
    seconds: dict[bool, list[float]] = {False: [], True: []}
    write_seconds: dict[bool, list[float]] = {False: [], True: []}
    sizes: dict[bool, int] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(frames):
            for denoised in (False, True):
                settings = RenderSettings(spp=8, max_depth=6, resolution=(SIZE, SIZE), denoise=denoised,
                                          denoise_quality="fast")
                path = Path(tmp) / f"{k}-{denoised}.exr"
                t = time.perf_counter()
                render.render_frame(scene, k / 2, settings, path, mi, variant=mi.variant())
                if k:  # the first of each compiles kernels and builds the denoiser
                    seconds[denoised].append(time.perf_counter() - t)
                    write_seconds[denoised].append(writes[-1])
                sizes[denoised] = path.stat().st_size
    render.write_exr = write_exr
    print(f"frame costs: swing {SIZE}x{SIZE}, 8 spp, depth 6, {threads} thread(s), median of {frames - 1} frames")
    for denoised in (False, True):
        print(f"  {'denoised (fast)' if denoised else 'raw':<16} frame {np.median(seconds[denoised]):.3f} s, "
              f"EXR write {np.median(write_seconds[denoised]):.3f} s, {sizes[denoised] / 1e6:.1f} MB")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--explore", nargs="?", const="presets", choices=sorted(CANDIDATES), default=None)
    ap.add_argument("--frame-costs", action="store_true")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--frames", type=int, default=48)
    ap.add_argument("--larger-frames", type=int, default=8)
    args = ap.parse_args()
    if args.frame_costs:
        frame_costs(args.threads)
    elif args.explore:
        explore(args.threads, args.explore)
    else:
        presets_table(args.frames, args.larger_frames)


if __name__ == "__main__":
    main()
