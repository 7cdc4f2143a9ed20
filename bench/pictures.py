"""The README's comparison pictures: one frame as the original raytracer drew it (shared/oracle),
as the whitted integrator draws it (--compat booga --spp 1) and as the path tracer does (the
`final` preset's look, converged at 256 spp, displayed with its sRGB view), side by side, with the
share of the displayed pixels within 3/255 of the original's for each.

    .venv/bin/python bench/pictures.py [bike_bike_0 swing_0 ...]   # -> docs/img/integrators_<name>.png
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"
sys.path.insert(0, str(ROOT))

from renderfarm.scene.backend import prefer_compatible_llvm  # noqa: E402

prefer_compatible_llvm()


def main(names: list[str]) -> None:
    import bsdl
    from bsdl.pose import pose
    from renderfarm.frame.render import render_posed
    from renderfarm.io.tonemap import to_display8, write_png
    from renderfarm.scene import backend
    from renderfarm.scene.translate import RenderSettings

    sys.path.insert(0, str(ROOT / "tests" / "renderfarm"))
    from test_whitted_oracle import _read_png, _scene_of  # the oracle's naming, in one place

    mi = backend.activate(backend.choose("auto"))
    out = ROOT / "docs" / "img"
    out.mkdir(parents=True, exist_ok=True)
    for name in names:
        path, frame = _scene_of(name)
        original = _read_png(mi, SHARED / "oracle" / "img" / f"{name}.png").astype(np.uint8)
        height, width = original.shape[:2]
        scene = bsdl.parse(path)
        posed = pose(scene, frame, compat="booga")
        panels, shares = [original], []
        for integrator, spp in (("whitted", 1), ("path", 256)):
            settings = RenderSettings(spp=spp, resolution=(width, height), compat="booga", integrator=integrator)
            image = render_posed(posed, settings, mi).image[..., :3]
            shown = to_display8(image, settings.view)
            panels.append(shown)
            # What a user sees of each (the path tracer's frames through its sRGB view) against the
            # original's bytes.
            shares.append(float((np.abs(shown.astype(int) - original.astype(int)).max(axis=2) <= 3).mean()))
        gap = np.full((height, 4, 3), 255, dtype=np.uint8)
        strip = np.concatenate([panels[0], gap, panels[1], gap, panels[2]], axis=1)
        write_png(out / f"integrators_{name}.png", strip.repeat(2, axis=0).repeat(2, axis=1))
        print(f"{name}: whitted {shares[0]:.2%}, path {shares[1]:.2%} of the pixels within 3/255 of the original "
              f"as displayed -> {out / f'integrators_{name}.png'}")


if __name__ == "__main__":
    main(sys.argv[1:] or ["bike_bike_0", "swing_0", "molecules_benzen_0"])
