"""Golden-image checks that CI can trust, in layers, cheapest first.

Layer 1, posed-scene snapshots: the canonical JSON of `bsdl.pose.to_json(pose(scene, frame))` for
each golden frame, floats rounded to `PRECISION` significant digits (and values below `ZERO` in
magnitude written as 0, so that 1e-17 from a cosine of 90 degrees and -0.0 do not differ between
machines), compared exactly. A difference names the shape path and field. No renderer is involved:
it catches animation and translation-input changes on any machine, without noise.

Layer 2, pixel goldens for the same backend: small frames (64x64 by default), fixed per-frame
seeds (`render_frame`'s `base_seed`) and sample counts, the box filter, compared on linear float
values with the tolerances of `Tolerance` (the semantics of OpenImageIO's idiff: --fail,
--failrelative, --failpercent, --hardfail). The golden's `golden.json` records the variant and the
versions that made it; a run with another variant does not compare pixels and says so (layer 3, a
statistical cross-backend comparison, is not implemented).

Layer 4, reports: on failure `write_report` leaves an HTML page with reference, result and
amplified difference images (PNG) and the numbers. `run_check(..., update=True)` rewrites goldens;
nothing is ever rewritten otherwise.

Goldens are stored as float16 ZIP EXRs (about 20-30 KB at 64x64): half floats carry 11
significant bits, a relative quantisation error of at most 2**-11 = 0.05 %, which is two orders of
magnitude below the default relative tolerance (5 %) and the Monte Carlo noise at the golden sample
count; the result image is compared at full float32 precision.
"""

from __future__ import annotations

import html
import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from renderfarm.errors import RenderError
from renderfarm.versions import versions

FORMAT = 1
PRECISION = 9  # significant digits of every float in a snapshot
ZERO = 1e-12  # |x| below this is written as 0 in a snapshot
GOLDEN_JSON = "golden.json"
LAYER3_NOTE = "for a comparison across backends use the statistical layer: render-anim check --statistical"


# ---------------------------------------------------------------- layer 1: posed-scene snapshots

def _canonical(value: Any) -> Any:
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return value
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        x = float(value)
        if not math.isfinite(x):
            return repr(x)
        if abs(x) < ZERO:
            return 0.0
        return float(f"{x:.{PRECISION}g}")
    if isinstance(value, dict):
        return {str(k): _canonical(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_canonical(v) for v in value]
    if isinstance(value, np.ndarray):
        return _canonical(value.tolist())
    return str(value)


def snapshot(scene, frame: float, *, compat: str | None = None, cache: dict | None = None) -> dict[str, Any]:  # noqa: ANN001
    """The canonical posed scene at `frame`: `to_json` without the exact-float hash, rounded."""
    from bsdl.pose import pose, to_json

    data = to_json(pose(scene, frame, compat=compat, cache=cache))
    data.pop("hash", None)  # a hash of unrounded floats: not portable across machines
    return _canonical(data)


def snapshot_text(snap: dict[str, Any]) -> str:
    """The stored form: sorted keys, two-space indent, one trailing newline (diff-friendly)."""
    return json.dumps(snap, indent=1, sort_keys=True) + "\n"


def _shape_keys(shapes: list[dict]) -> list[str]:
    """Shape paths repeat (two cylinders in one list): the k-th occurrence is `path#k`."""
    seen: dict[str, int] = {}
    out = []
    for s in shapes:
        p = s.get("path", "?")
        k = seen.get(p, 0)
        seen[p] = k + 1
        out.append(f"{p}#{k}")
    return out


def _diff(a: Any, b: Any, where: str, out: list[str], limit: int) -> None:
    if len(out) >= limit:
        return
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            if k not in b:
                out.append(f"{where}.{k}: removed (was {_short(a[k])})")
            elif k not in a:
                out.append(f"{where}.{k}: added ({_short(b[k])})")
            else:
                _diff(a[k], b[k], f"{where}.{k}", out, limit)
    elif isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        for i, (x, y) in enumerate(zip(a, b)):
            _diff(x, y, f"{where}[{i}]", out, limit)
    elif a != b:
        out.append(f"{where}: {_short(a)} -> {_short(b)}")


def _short(v: Any, n: int = 120) -> str:
    text = json.dumps(v, sort_keys=True)
    return text if len(text) <= n else text[: n - 3] + "..."


def compare_snapshots(golden: dict[str, Any], current: dict[str, Any], limit: int = 50) -> list[str]:
    """Readable differences, golden -> current; empty when equal. Shapes are matched by path (and
    occurrence), so a difference reads e.g. `shape swing/list/turn/seat/list/box#0: to_world[1][3]:
    0.5 -> 0.6`."""
    out: list[str] = []
    for key in sorted(set(golden) | set(current)):
        if key == "shapes":
            continue
        if key not in current:
            out.append(f"{key}: removed")
        elif key not in golden:
            out.append(f"{key}: added")
        else:
            _diff(golden[key], current[key], key, out, limit)
    gs, cs = golden.get("shapes") or [], current.get("shapes") or []
    gmap = dict(zip(_shape_keys(gs), gs))
    cmap = dict(zip(_shape_keys(cs), cs))
    for key in gmap:
        if key not in cmap:
            out.append(f"shape {key}: removed")
    for key in cmap:
        if key not in gmap:
            out.append(f"shape {key}: added")
    for key, g in gmap.items():
        if key in cmap and g != cmap[key]:
            sub: list[str] = []
            _diff(g, cmap[key], "", sub, limit)
            out.extend(f"shape {key}: {d.lstrip('.')}" for d in sub)
    if list(gmap) == [k for k in cmap if k in gmap] and list(cmap) != list(gmap) and not out:
        out.append("shapes: same shapes in a different order")
    return out[:limit] + ([f"... and more (first {limit} shown)"] if len(out) > limit else [])


# ---------------------------------------------------------------- layer 2: pixel comparison

@dataclass(frozen=True, slots=True)
class Tolerance:
    """When a result image matches its golden (idiff's semantics, on linear RGB; alpha ignored).

    A pixel *fails* when any channel has |result - golden| > fail + failrelative * |golden|.
    The check passes when at most `failpercent` % of the pixels fail and no channel anywhere has
    |result - golden| > hardfail + hardfailrelative * |golden| (idiff's --hardfail is absolute only;
    Monte Carlo noise grows with the value, so the hard limit does too).

    Defaults were measured (see README "Golden checks in CI"): two llvm_ad_rgb renders of the
    repository's golden scenes at 1024 spp (box filter) and different seeds differ by at most ~0.11
    on diffuse pixels of value ~0.5, and by up to 0.6 on the edges of specular highlights of value
    4-14 (per-pixel standard deviation up to 5 % there), with at most ~1.1 % of the pixels over
    0.02 + 5 %. Fewer samples need looser tolerances (at 256 spp: 4x the pixels over the limit).
    """

    fail: float = 0.02  # absolute difference a pixel may have...
    failrelative: float = 0.05  # ...plus this fraction of the golden value
    failpercent: float = 3.0  # % of pixels allowed to exceed fail + failrelative * |golden|
    hardfail: float = 0.3  # no pixel may exceed hardfail + hardfailrelative * |golden|
    hardfailrelative: float = 0.25


@dataclass(slots=True)
class ImageComparison:
    passed: bool
    failed_pixels: int
    total_pixels: int
    failed_percent: float
    hard_pixels: int
    max_abs: float
    max_at: tuple[int, int]  # (x, y)
    mean_abs: float
    shape_mismatch: str | None = None

    def summary(self) -> str:
        if self.shape_mismatch:
            return self.shape_mismatch
        return (f"{self.failed_pixels}/{self.total_pixels} pixels ({self.failed_percent:.2f} %) over the tolerance, "
                f"{self.hard_pixels} over the hard limit; max |diff| {self.max_abs:.4g} at x={self.max_at[0]} "
                f"y={self.max_at[1]}, mean |diff| {self.mean_abs:.4g}")


def _failing_pixels(g: np.ndarray, r: np.ndarray, tol: Tolerance) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(|difference| with non-finite values as inf, failing mask, hard-failing mask) of two
    (H, W, 3) float64 images: the one rule the check and the report's mask both use."""
    diff = np.abs(r - g)
    diff = np.where(np.isfinite(diff), diff, np.inf)
    magnitude = np.abs(np.nan_to_num(g))
    failing = (diff > tol.fail + tol.failrelative * magnitude).any(axis=-1)
    hard = (diff > tol.hardfail + tol.hardfailrelative * magnitude).any(axis=-1)
    return diff, failing, hard


def compare_images(golden: np.ndarray, result: np.ndarray, tol: Tolerance | None = None) -> ImageComparison:
    """Compare two (H, W, >=3) linear images with `tol` (see Tolerance)."""
    tol = tol or Tolerance()
    g = np.asarray(golden, dtype=np.float64)[..., :3]
    r = np.asarray(result, dtype=np.float64)[..., :3]
    if g.shape != r.shape:
        return ImageComparison(False, 0, 0, 100.0, 0, math.inf, (0, 0), math.inf,
                               f"image size differs: golden {g.shape[1]}x{g.shape[0]}, result {r.shape[1]}x{r.shape[0]}")
    diff, failing, hard = _failing_pixels(g, r, tol)
    total = failing.size
    nfail = int(failing.sum())
    pct = 100.0 * nfail / max(1, total)
    per_pixel = diff.max(axis=-1)
    y, x = np.unravel_index(int(np.argmax(per_pixel)), per_pixel.shape) if total else (0, 0)
    passed = pct <= tol.failpercent and not hard.any()
    return ImageComparison(bool(passed), nfail, total, pct, int(hard.sum()), float(per_pixel.max(initial=0.0)),
                           (int(x), int(y)), float(diff.mean()) if total else 0.0)


# ---------------------------------------------------------------- golden files

@dataclass(frozen=True, slots=True)
class GoldenSettings:
    """How pixel goldens are rendered (recorded in golden.json, reused by every check)."""

    resolution: tuple[int, int] = (64, 64)
    spp: int = 1024
    max_depth: int = 6
    base_seed: int = 0
    compat: str | None = None
    integrator: str = "path"  # goldens written before the whitted integrator are path-traced
    # Render through the denoiser (the pipeline users run) but compare the raw layer: the raw
    # frame follows the sampling noise the tolerances and the statistical test are built on,
    # while the denoised one is a deterministic but biased function of it that changes with the
    # OIDN version and model.
    denoise: bool = False

    @classmethod
    def from_meta(cls, meta: dict[str, Any]) -> GoldenSettings:
        """The settings a golden.json records."""
        return cls(**{**meta["settings"], "resolution": tuple(meta["settings"]["resolution"])})


def load_golden(golden_dir: Path) -> dict[str, Any]:
    path = Path(golden_dir) / GOLDEN_JSON
    try:
        meta = json.loads(path.read_text())
    except FileNotFoundError:
        raise RenderError(f"{path}: no golden here; create it with --update") from None
    except ValueError as err:
        raise RenderError(f"{path}: not valid JSON ({err})") from None
    if meta.get("format") != FORMAT:
        raise RenderError(f"{path}: golden format {meta.get('format')!r}, this render-anim reads {FORMAT}")
    return meta


# ---------------------------------------------------------------- the check

@dataclass(slots=True)
class FrameCheck:
    frame: float
    snapshot_diffs: list[str] = field(default_factory=list)
    image: ImageComparison | None = None
    pixels_skipped: str | None = None  # why the pixel layer did not run
    golden_rgba: np.ndarray | None = None
    result_rgba: np.ndarray | None = None
    flip_mean: float | None = None  # perceptual error, reported in failure pages only

    @property
    def passed(self) -> bool:
        return not self.snapshot_diffs and (self.image is None or self.image.passed)


@dataclass(slots=True)
class CheckResult:
    scene: str
    golden_dir: str
    status: str  # "pass", "fail", "error", "updated"
    frames: list[FrameCheck] = field(default_factory=list)
    messages: list[str] = field(default_factory=list)
    report: str | None = None
    variant: str | None = None
    view: str = "srgb"  # how the rendered frames are meant to be seen (the report shows them so)

    @property
    def exit_code(self) -> int:
        return {"pass": 0, "updated": 0, "fail": 1}.get(self.status, 2)

    def text(self) -> str:
        lines = [f"{self.status.upper()}: {self.scene} against {self.golden_dir}"
                 + (f" ({self.variant})" if self.variant else "")]
        for fc in self.frames:
            state = "ok" if fc.passed else "FAIL"
            lines.append(f"  frame {fc.frame:g}: {state}")
            if fc.snapshot_diffs:
                lines.append(f"    layer 1 (posed scene): {len(fc.snapshot_diffs)} difference(s)")
                lines.extend(f"      {d}" for d in fc.snapshot_diffs)
            else:
                lines.append("    layer 1 (posed scene): identical")
            if fc.image is not None:
                lines.append(f"    layer 2 (pixels): {'ok' if fc.image.passed else 'FAIL'}: {fc.image.summary()}")
            elif fc.pixels_skipped:
                lines.append(f"    layer 2 (pixels): SKIPPED: {fc.pixels_skipped}")
        lines.extend(self.messages)
        if self.report:
            lines.append(f"report: {self.report}")
        return "\n".join(lines)


def _render(scene, frames: list[float], gs: GoldenSettings, out_dir: Path, mi, variant: str  # noqa: ANN001
            ) -> tuple[dict[float, np.ndarray], str]:
    """The golden's frames rendered as any render is (farm.job.run_job, in this process with the
    active backend `mi`), each as the layer the golden compares (the raw one when denoised), and
    the view the frames record (how a report shows them)."""
    from renderfarm.farm.frames import frame_filename
    from renderfarm.farm.job import InProcess, RenderJob, run_job
    from renderfarm.io.exr import read_exr
    from renderfarm.scene.translate import RenderSettings

    settings = RenderSettings(spp=gs.spp, max_depth=gs.max_depth, resolution=tuple(gs.resolution), compat=gs.compat,
                              denoise=gs.denoise, integrator=gs.integrator)
    job = RenderJob(scene, Path(scene.path), tuple(frames), out_dir, settings, variant=variant,
                    base_seed=gs.base_seed, force=True, retries=0, executor=InProcess(mi), movie=None)
    report = run_job(job).farm
    if report.failed or report.stopped:
        frame, why = next(iter(report.failed.items()), (frames[0], report.stopped))
        raise RenderError(f"frame {frame:g} did not render: {why}")
    # The layer the frames have: raw only where they were denoised (never by the whitted integrator).
    layer = "raw" if settings.denoise else None
    images = {f: read_exr(out_dir / frame_filename(f), layer)[0] for f in frames}
    return images, settings.view  # what the frames' headers record


def _activate(variant: str):  # noqa: ANN202 - (mi, variant)
    from renderfarm.scene import backend

    choice = backend.choose(variant)
    return backend.activate(choice), choice.variant


def run_check(scene_path: str | Path, golden_dir: str | Path, *, frames: list[float] | None = None,
              update: bool = False, variant: str = "auto", report_dir: str | Path | None = None,
              tolerance: Tolerance | None = None, settings: GoldenSettings | None = None,
              pixels: bool = True, mi=None) -> CheckResult:  # noqa: ANN001
    """Check SCENE against the golden in `golden_dir` (or rewrite it with `update=True`).

    `frames` defaults to the golden's frames (with `update` and no golden yet: frame 0).
    `settings` only applies to `update` (a check always renders with the golden's settings).
    `pixels=False` runs layer 1 only. `mi` may be an already activated mitsuba module (its variant
    is then taken from renderfarm.scene.backend's active choice). Errors are returned as status
    "error", never raised."""
    import tempfile

    import bsdl
    from renderfarm.farm.frames import frame_stem

    golden_dir = Path(golden_dir)
    result = CheckResult(str(scene_path), str(golden_dir), "error")
    try:
        scene = bsdl.parse(scene_path)
        meta = None if update and not (golden_dir / GOLDEN_JSON).exists() else load_golden(golden_dir)
        if update:
            return _update(scene, scene_path, golden_dir, meta, frames, variant, settings, pixels, mi, result)
        assert meta is not None
        if frames is None:
            frames = [float(f) for f in meta["frames"]]
        missing = [f for f in frames if f not in [float(x) for x in meta["frames"]]]
        if missing:
            raise RenderError(f"frame(s) {', '.join(f'{f:g}' for f in missing)} not in the golden "
                              f"(it has {', '.join(f'{float(f):g}' for f in meta['frames'])}); add them with --update")
        gs = GoldenSettings.from_meta(meta)
        cache: dict = {}
        for f in frames:
            fc = FrameCheck(f)
            stored = json.loads((golden_dir / f"{frame_stem(f)}.json").read_text())
            fc.snapshot_diffs = compare_snapshots(stored, snapshot(scene, f, compat=gs.compat, cache=cache))
            result.frames.append(fc)
        if pixels and meta.get("pixels", True):
            if mi is None:
                mi, used = _activate(variant)
            else:
                used = _active_variant()
            result.variant = used
            if used != meta["variant"]:
                why = (f"the golden was rendered with {meta['variant']}, this run uses {used}; pixels are only "
                       f"compared for the same variant ({LAYER3_NOTE}); layer 1 still ran")
                for fc in result.frames:
                    fc.pixels_skipped = why
            else:
                if meta.get("versions") != versions():
                    result.messages.append(f"note: golden made with {meta.get('versions')}, this run has "
                                           f"{versions()}; comparing pixels anyway (same variant)")
                tol = tolerance or Tolerance(**meta.get("tolerance", {}))
                from renderfarm.io.exr import read_exr

                with tempfile.TemporaryDirectory(prefix="render-anim-check-") as tmp:
                    images, result.view = _render(scene, [fc.frame for fc in result.frames], gs, Path(tmp), mi, used)
                for fc in result.frames:
                    ref, _ = read_exr(golden_dir / f"{frame_stem(fc.frame)}.exr")
                    fc.golden_rgba, fc.result_rgba = ref, images[fc.frame]
                    fc.image = compare_images(ref, fc.result_rgba, tol)
                result.messages.append(f"tolerance: {_fmt_tol(tol)}")
        else:
            for fc in result.frames:
                fc.pixels_skipped = "pixel layer disabled" if not pixels else "the golden has no pixel images"
        result.status = "pass" if all(fc.passed for fc in result.frames) else "fail"
        if result.status == "fail" and report_dir is not None:
            result.report = str(write_report(result, Path(report_dir), tolerance or Tolerance(**meta.get("tolerance", {}))))
    except (RenderError, bsdl.BSDLError, OSError, ValueError, KeyError) as err:
        result.status = "error"
        msg = err.format() if isinstance(err, bsdl.BSDLError) else str(err)
        result.messages.append(f"error: {msg}")
    return result


def _active_variant() -> str:
    from renderfarm.scene import backend

    return backend.require_active().variant


def _fmt_tol(t: Tolerance) -> str:
    return (f"fail {t.fail:g} + failrelative {t.failrelative:g} x |golden|, failpercent {t.failpercent:g} %, "
            f"hardfail {t.hardfail:g} + {t.hardfailrelative:g} x |golden|")


def _update(scene, scene_path, golden_dir: Path, meta, frames, variant, settings, pixels, mi,  # noqa: ANN001
            result: CheckResult) -> CheckResult:
    from renderfarm.farm.frames import frame_stem
    from renderfarm.io.exr import write_exr

    if frames is None:
        frames = [float(f) for f in meta["frames"]] if meta else [0.0]
    if settings is None:
        settings = (GoldenSettings.from_meta(meta)
                    if meta else GoldenSettings())
    tol = Tolerance(**meta["tolerance"]) if meta and "tolerance" in meta else Tolerance()
    golden_dir.mkdir(parents=True, exist_ok=True)
    cache: dict = {}
    used = None
    if pixels:
        if mi is None:
            mi, used = _activate(variant)
        else:
            used = _active_variant()
    import tempfile

    stale = {p.name for p in golden_dir.glob("frame_*")}
    images: dict[float, np.ndarray] = {}
    if pixels:
        with tempfile.TemporaryDirectory(prefix="render-anim-golden-") as tmp:
            images, _ = _render(scene, frames, settings, Path(tmp), mi, used)
    for f in frames:
        stem = frame_stem(f)
        (golden_dir / f"{stem}.json").write_text(snapshot_text(snapshot(scene, f, compat=settings.compat,
                                                                        cache=cache)))
        stale.discard(f"{stem}.json")
        if pixels:
            write_exr(golden_dir / f"{stem}.exr", images[f], {"frame": float(f), "variant": used,
                                                            "layer": "raw" if settings.denoise else "RGBA"}, half=True)
            stale.discard(f"{stem}.exr")
        result.frames.append(FrameCheck(f))
    for name in stale:
        (golden_dir / name).unlink()
    info = {"format": FORMAT, "scene": Path(scene_path).name, "frames": frames, "pixels": bool(pixels),
            "variant": used, "versions": versions(),
            "settings": {**asdict(settings), "resolution": list(settings.resolution)},
            "tolerance": asdict(tol), "snapshot_precision": PRECISION, "exr": "float16 RGBA, ZIP"}
    (golden_dir / GOLDEN_JSON).write_text(json.dumps(info, indent=2) + "\n")
    result.status = "updated"
    result.variant = used
    result.messages.append(f"updated {len(frames)} golden frame(s) in {golden_dir}"
                           + (f" ({used}, {settings.resolution[0]}x{settings.resolution[1]}, {settings.spp} spp)"
                              if pixels else " (snapshots only)"))
    return result


# ---------------------------------------------------------------- layer 4: reports

def perceptual_error(golden_rgb: np.ndarray, result_rgb: np.ndarray) -> tuple[np.ndarray | None, float | None]:
    """HDR-FLIP (NVIDIA's perceptual difference, the flip-evaluator package) of two linear images:
    the magma-coloured error map as uint8 and the mean error; (None, None) without the package.
    Reported in the failure page, not used to decide pass or fail (yet)."""
    try:
        import flip_evaluator
    except ImportError:
        return None, None
    error_map, mean, _ = flip_evaluator.evaluate(np.ascontiguousarray(golden_rgb, dtype=np.float32),
                                                 np.ascontiguousarray(result_rgb, dtype=np.float32), "HDR",
                                                 inputsRGB=False)
    return (np.clip(np.asarray(error_map) * 255 + 0.5, 0, 255)).astype(np.uint8), float(mean)


def write_report(result: CheckResult, out_dir: Path, tol: Tolerance | None = None, amplify: float = 10.0) -> Path:
    """An HTML page in `out_dir` (index.html) with, per frame, reference, result and |difference|
    x `amplify` images, a mask of failing (red) and hard-failing (white) pixels, the numbers and the
    snapshot differences. The result EXRs are kept beside it (to inspect or adopt). Reference and
    result are shown through the frames' view (result.view); the difference, a diagnostic and no
    picture, through the sRGB curve, which makes small differences visible."""
    from renderfarm.farm.frames import frame_stem
    from renderfarm.io.exr import write_exr
    from renderfarm.io.tonemap import to_display8, to_srgb8, write_png

    tol = tol or Tolerance()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    rows = []
    for fc in result.frames:
        stem = frame_stem(fc.frame)
        cells = []
        if fc.golden_rgba is not None and fc.result_rgba is not None and fc.golden_rgba.shape == fc.result_rgba.shape:
            g, r = fc.golden_rgba[..., :3], fc.result_rgba[..., :3]
            d, failing, hard = _failing_pixels(g.astype(np.float64), r.astype(np.float64), tol)
            mask = np.zeros(g.shape, np.uint8)
            mask[failing] = (255, 0, 0)
            mask[hard] = (255, 255, 255)
            images = {"reference": to_display8(g, result.view), "result": to_display8(r, result.view),
                      f"difference x{amplify:g}": to_srgb8(d * amplify),
                      "failing pixels": mask}
            flip_map, flip_mean = perceptual_error(g, r)
            if flip_map is not None:
                images[f"FLIP (mean {flip_mean:.4f})"] = flip_map
                fc.flip_mean = flip_mean
            for label, img in images.items():
                name = f"{stem}_{label.split()[0]}.png"
                # nearest-neighbour upscale so 64x64 frames are visible
                k = max(1, 256 // max(img.shape[:2]))
                write_png(out_dir / name, np.repeat(np.repeat(img, k, 0), k, 1))
                cells.append(f"<figure><img src='{name}'><figcaption>{html.escape(label)}</figcaption></figure>")
            write_exr(out_dir / f"{stem}_result.exr", fc.result_rgba, {"frame": float(fc.frame)})
        numbers = [f"layer 1 (posed scene): {'identical' if not fc.snapshot_diffs else f'{len(fc.snapshot_diffs)} difference(s)'}"]
        numbers += [f"&nbsp;&nbsp;{html.escape(d)}" for d in fc.snapshot_diffs]
        if fc.image is not None:
            numbers.append(f"layer 2 (pixels): {'ok' if fc.image.passed else 'FAIL'}: {html.escape(fc.image.summary())}")
            if fc.flip_mean is not None:
                numbers.append(f"perceptual error (HDR-FLIP, reported, not gating): mean {fc.flip_mean:.4f}")
        elif fc.pixels_skipped:
            numbers.append(f"layer 2 (pixels): skipped: {html.escape(fc.pixels_skipped)}")
        state = "ok" if fc.passed else "FAIL"
        rows.append(f"<section class='{state}'><h2>frame {fc.frame:g}: {state}</h2><div>{''.join(cells)}</div>"
                    f"<pre>{'<br>'.join(numbers)}</pre></section>")
    page = (f"<!doctype html><meta charset='utf-8'><title>render-anim check: {html.escape(result.scene)}</title>"
            "<style>body{font-family:sans-serif;background:#222;color:#ddd}figure{display:inline-block;margin:4px}"
            "img{image-rendering:pixelated;width:256px}.FAIL h2{color:#f66}.ok h2{color:#6c6}pre{white-space:pre-wrap}"
            f"</style><h1>{result.status.upper()}: {html.escape(result.scene)}</h1>"
            f"<p>golden {html.escape(result.golden_dir)}, variant {html.escape(str(result.variant))}, "
            f"view {html.escape(result.view)}; "
            f"tolerance: {html.escape(_fmt_tol(tol))}</p>" + "".join(rows)
            + "<p>" + "<br>".join(html.escape(m) for m in result.messages) + "</p>")
    path = out_dir / "index.html"
    path.write_text(page)
    return path
