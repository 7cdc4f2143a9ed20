"""Layer 3 of the golden check: a statistical comparison that holds across backends.

Path-traced frames from two backends (llvm, scalar, cuda) are independent estimates of the same
image, so their pixels cannot be compared directly. Instead, as Mitsuba's own render tests do,
each side is estimated by K independent renders (different seeds): per pixel and channel a mean
and the variance of that mean. Welch's t-test (Welch-Satterthwaite degrees of freedom) gives a
p-value per value, and the Sidak correction for the N values tested keeps the chance of a false
alarm for the whole image at `alpha`. A real change (a material, a moved object) shifts many
means by many standard errors and fails.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

_TINY = 1e-300


def _lgamma(x: np.ndarray) -> np.ndarray:
    return np.frompyfunc(math.lgamma, 1, 1)(x).astype(float)


def _betacf(a: np.ndarray, b: np.ndarray, x: np.ndarray, iterations: int = 300) -> np.ndarray:
    """Continued fraction of the incomplete beta function (Lentz's method, vectorised)."""
    qab, qap, qam = a + b, a + 1.0, a - 1.0
    c = np.ones_like(x)
    d = 1.0 - qab * x / qap
    d = 1.0 / np.where(np.abs(d) < _TINY, _TINY, d)
    h = d.copy()
    for m in range(1, iterations + 1):
        m2 = 2 * m
        aa = m * (b - m) * x / ((qam + m2) * (a + m2))
        d = 1.0 + aa * d
        d = 1.0 / np.where(np.abs(d) < _TINY, _TINY, d)
        c = 1.0 + aa / c
        c = np.where(np.abs(c) < _TINY, _TINY, c)
        h *= d * c
        aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2))
        d = 1.0 + aa * d
        d = 1.0 / np.where(np.abs(d) < _TINY, _TINY, d)
        c = 1.0 + aa / c
        c = np.where(np.abs(c) < _TINY, _TINY, c)
        delta = d * c
        h *= delta
        if np.all(np.abs(delta - 1.0) < 1e-14):
            break
    return h


def regularized_beta(a: np.ndarray, b: np.ndarray, x: np.ndarray) -> np.ndarray:
    """I_x(a, b) for arrays (0 <= x <= 1)."""
    a, b, x = np.broadcast_arrays(np.asarray(a, float), np.asarray(b, float), np.clip(np.asarray(x, float), 0, 1))
    out = np.where(x <= 0, 0.0, 1.0)
    inside = (x > 0) & (x < 1)
    if inside.any():
        ai, bi, xi = a[inside], b[inside], x[inside]
        front = np.exp(_lgamma(ai + bi) - _lgamma(ai) - _lgamma(bi) + ai * np.log(xi) + bi * np.log1p(-xi))
        direct = xi < (ai + 1) / (ai + bi + 2)
        value = np.where(direct, front * _betacf(ai, bi, xi) / ai,
                         1.0 - front * _betacf(bi, ai, 1.0 - xi) / bi)
        out[inside] = value
    return out


def t_two_sided_p(t: np.ndarray, dof: np.ndarray) -> np.ndarray:
    """P(|T| >= |t|) for Student's t with `dof` degrees of freedom."""
    t = np.abs(np.asarray(t, float))
    dof = np.asarray(dof, float)
    return regularized_beta(dof / 2.0, np.full_like(dof, 0.5), dof / (dof + t * t))


@dataclass(frozen=True, slots=True)
class Estimate:
    """K independent renders of one frame: per-value mean and the variance of that mean."""

    mean: np.ndarray
    var_of_mean: np.ndarray
    renders: int


def estimate(images: list[np.ndarray]) -> Estimate:
    """Mean and variance of the mean over independent renders (RGB channels)."""
    stack = np.stack([img[..., :3].astype(np.float64) for img in images])
    k = len(images)
    if k < 2:
        raise ValueError("a statistical estimate needs at least 2 independent renders")
    return Estimate(stack.mean(axis=0), stack.var(axis=0, ddof=1) / k, k)


@dataclass(frozen=True, slots=True)
class ZTest:
    passed: bool
    alpha: float
    threshold: float  # the per-value p-value below which a value counts as different
    tested: int
    rejected: int
    min_p: float
    worst: tuple[int, int, int]  # (row, column, channel) of the smallest p-value

    def summary(self) -> str:
        state = "ok" if self.passed else "FAIL"
        return (f"{state}: {self.rejected}/{self.tested} values differ significantly (Welch t-test, Sidak-"
                f"corrected to p < {self.threshold:.3g} for alpha {self.alpha:g}); smallest p {self.min_p:.3g} "
                f"at x={self.worst[1]} y={self.worst[0]} channel {'RGB'[self.worst[2]]}")


def welch_test(reference: Estimate, candidate: Estimate, alpha: float = 0.01) -> ZTest:
    """Per-value Welch t-test with the Sidak correction (see the module docstring)."""
    diff = candidate.mean - reference.mean
    var = reference.var_of_mean + candidate.var_of_mean
    both_constant = var <= 0
    t = np.where(both_constant, 0.0, diff / np.sqrt(np.where(both_constant, 1.0, var)))
    v1, v2 = reference.var_of_mean, candidate.var_of_mean
    denom = v1 * v1 / max(reference.renders - 1, 1) + v2 * v2 / max(candidate.renders - 1, 1)
    dof = np.where(denom > 0, var * var / np.where(denom > 0, denom, 1.0), 1.0)
    p = t_two_sided_p(t, np.maximum(dof, 1.0))
    # Values that are constant on both sides (background, unlit colours) differ only if their
    # constants do.
    p = np.where(both_constant, np.where(np.abs(diff) > 1e-6, 0.0, 1.0), p)
    n = p.size
    threshold = 1.0 - (1.0 - alpha) ** (1.0 / n)
    rejected = int((p < threshold).sum())
    worst = np.unravel_index(int(np.argmin(p)), p.shape)
    return ZTest(rejected == 0, alpha, threshold, n, rejected, float(p.min()), tuple(int(i) for i in worst))


# ------------------------------------------------------------------------------ references on disk

STAT_JSON = "statistical.json"


@dataclass(frozen=True, slots=True)
class StatSettings:
    renders: int = 16
    spp: int = 32
    resolution: tuple[int, int] = (48, 48)
    max_depth: int = 6
    alpha: float = 0.01


def _renders(scene, frame: float, s: StatSettings, mi, variant: str, seed_base: int, tmp) -> list[np.ndarray]:  # noqa: ANN001
    from pathlib import Path

    from renderfarm.frame.render import render_frame
    from renderfarm.io.exr import read_exr
    from renderfarm.scene.translate import RenderSettings

    settings = RenderSettings(spp=s.spp, max_depth=s.max_depth, resolution=tuple(s.resolution))
    images = []
    cache: dict = {}  # one pose and one translation of the frame for all the renders
    for k in range(s.renders):
        result = render_frame(scene, frame, settings, Path(tmp) / f"{k}.exr", mi, variant=variant, cache=cache,
                              base_seed=seed_base + k)
        images.append(read_exr(result.path)[0])
    return images


def make_reference(scene, frames: list[float], golden_dir, s: StatSettings, mi, variant: str) -> None:  # noqa: ANN001
    """Render and store the high-sample reference (mean and variance of the mean per value)."""
    import json
    import tempfile
    from pathlib import Path

    from renderfarm.farm.frames import frame_stem
    from renderfarm.io.exr import write_exr

    golden_dir = Path(golden_dir)
    with tempfile.TemporaryDirectory(prefix="render-anim-stat-") as tmp:
        for f in frames:
            est = estimate(_renders(scene, f, s, mi, variant, 1_000_000, tmp))
            stem = frame_stem(f)
            ones = np.ones(est.mean.shape[:2] + (1,))
            write_exr(golden_dir / f"{stem}.mean.exr", np.concatenate([est.mean, ones], axis=2), {"frame": f})
            write_exr(golden_dir / f"{stem}.var.exr", np.concatenate([est.var_of_mean, ones], axis=2), {"frame": f})
    meta = {"variant": variant, "frames": frames, "settings": {"renders": s.renders, "spp": s.spp,
            "resolution": list(s.resolution), "max_depth": s.max_depth, "alpha": s.alpha}}
    from renderfarm.io.atomic import atomic_path

    with atomic_path(golden_dir / STAT_JSON) as tmp_path:
        tmp_path.write_text(json.dumps(meta, indent=1))


def check_against_reference(scene, golden_dir, frames: list[float] | None, mi, variant: str) -> list[tuple[float, ZTest]]:  # noqa: ANN001
    """Welch-test fresh renders (other seeds, this backend) against the stored reference."""
    import json
    import tempfile
    from pathlib import Path

    from renderfarm.errors import RenderError
    from renderfarm.farm.frames import frame_stem
    from renderfarm.io.exr import read_exr

    golden_dir = Path(golden_dir)
    try:
        meta = json.loads((golden_dir / STAT_JSON).read_text())
    except (OSError, ValueError) as exc:
        raise RenderError(f"{golden_dir}: no statistical reference ({exc}); make one with --statistical --update") from None
    st = meta["settings"]
    s = StatSettings(st["renders"], st["spp"], tuple(st["resolution"]), st["max_depth"], st["alpha"])
    frames = frames if frames is not None else [float(f) for f in meta["frames"]]
    out = []
    with tempfile.TemporaryDirectory(prefix="render-anim-stat-") as tmp:
        for f in frames:
            stem = frame_stem(f)
            mean, _ = read_exr(golden_dir / f"{stem}.mean.exr")
            var, _ = read_exr(golden_dir / f"{stem}.var.exr")
            reference = Estimate(mean[..., :3].astype(np.float64), var[..., :3].astype(np.float64), s.renders)
            candidate = estimate(_renders(scene, f, s, mi, variant, 2_000_000, tmp))
            out.append((f, welch_test(reference, candidate, s.alpha)))
    return out
