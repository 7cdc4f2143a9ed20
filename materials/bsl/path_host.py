"""The `Host` a BSL program runs on inside the path tracer (the `boogashader` Mitsuba texture).

The path tracer lights surfaces itself, so a program is asked for its colour under a stand-in
lighting (README "Shader programs in the path tracer"): one white light of intensity 1 shining
along the shading normal (at WPos + WNorm * 1e6, so N.L = 1 and `diffuse(k)` gives k), no
ambient light, no highlights (`highlights = False`: specular terms count 0), no shadows, and
`trace()` returning one fixed colour (black or white: the texture runs a program that traces
twice to find how much of what lies behind shows through). Everything is drjit arithmetic on
the namespace `m` (drjit.llvm.ad inside the traced megakernel, drjit.scalar per sample), so it
stays traceable: no reads back, no dr.any (`symbolic = True` makes the compiler refuse loops).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .compiler import MapTransforms

LIGHT_DISTANCE = 1e6  # the stand-in light's distance along the normal: N.L = 1 to ~1e-12


class ConstantMap:
    """A 4x4 column-vector affine map (p' = M @ [p, 1]) the same at every point, applied in
    float64 with its entries as Python constants (MapTransforms' `point` and `transposed`)."""

    def __init__(self, m: Any, rows: list[list[float]]) -> None:
        self.m, self.r = m, rows

    def point(self, p: Any) -> Any:
        r = self.r
        return self.m.Array3f64(*(r[i][0] * p.x + r[i][1] * p.y + r[i][2] * p.z + r[i][3] for i in range(3)))

    def transposed(self, v: Any) -> Any:
        r = self.r
        return self.m.Array3f64(*(r[0][i] * v.x + r[1][i] * v.y + r[2][i] * v.z for i in range(3)))


class PathFrame:
    """What a texture's host needs that does not change from point to point: the textured
    object's world -> object matrix, the texture's object -> texture matrix (column-vector 4x4,
    p' = M @ [p, 1]), the object's centre (object coordinates) and the images of the program."""

    def __init__(self, world_to_object: np.ndarray, object_to_texture: np.ndarray, centre: Any,
                 images: list) -> None:
        self.to_obj = np.asarray(world_to_object, dtype=float)
        self.from_obj = np.linalg.inv(self.to_obj)
        self.to_tex = np.asarray(object_to_texture, dtype=float)
        self.from_tex = np.linalg.inv(self.to_tex)
        # The four maps' top rows as Python floats, once (ConstantMap; MapTransforms' order).
        self.rows = [[[float(x) for x in row] for row in matrix[:3]]
                     for matrix in (self.to_obj, self.from_obj, self.to_tex, self.from_tex)]
        self.object_transformed = not np.allclose(self.to_obj, np.eye(4), rtol=0.0, atol=0.0)
        self.texture_transformed = not np.allclose(self.to_tex, np.eye(4), rtol=0.0, atol=0.0)
        self.centre = tuple(float(c) for c in centre)
        self.images = list(images)
        self._packed: dict[Any, tuple] = {}

    def packed(self, m: Any) -> tuple[Any, dict]:
        """(m.Float of every image, bottom row first, RGB interleaved; image -> texel offset)."""
        key = m.__name__
        if key not in self._packed:
            offsets, parts, at = {}, [], 0
            for image in self.images:
                offsets[id(image)] = at
                parts.append(np.asarray(image.pixels, dtype=np.float32).reshape(-1))
                at += image.width * image.height
            data = np.concatenate(parts) if parts else np.zeros(3, dtype=np.float32)
            self._packed[key] = (m.Float(data), offsets)
        return self._packed[key]


class PathHost(MapTransforms):
    """A `materials.bsl.Host` for one texture of one batch of hits (see the module docstring)."""

    highlights = False  # builtins._sums: specular terms are the path tracer's job
    symbolic = True  # evaluated inside Mitsuba's traced kernels: loops cannot test dr.any

    def __init__(self, m: Any, frame: PathFrame, wpos: Any, wnorm: Any, onorm: Any, traced: float) -> None:
        self.m, self.frame = m, frame
        self.scalar = m.__name__ == "drjit.scalar"
        self.lights = [(wpos + wnorm * LIGHT_DISTANCE, m.Array3f(1.0, 1.0, 1.0), m.Float64(1.0))]
        self.ambient = m.Array3f(0.0, 0.0, 0.0)
        self.object_transformed = frame.object_transformed
        self.texture_transformed = frame.texture_transformed
        self._onorm, self._traced, self._wpos = onorm, float(traced), wpos
        self._maps = [ConstantMap(m, rows) for rows in frame.rows]

    def centre(self) -> Any:
        return self.m.Array3f64(*self.frame.centre)

    def getnormal(self, p: Any, active: Any) -> Any:
        return self._onorm  # the hit's own normal in object coordinates (p is the hit, as a rule)

    def visible(self, p: Any, position: Any, radius: Any, active: Any) -> Any:
        return True  # the path tracer casts the shadows

    def trace(self, origin: Any, direction: Any, col: Any, active: Any) -> Any:
        return self.m.Array3f64(self._traced, self._traced, self._traced)

    def random(self, site: int) -> Any:
        """A hash of the hit point and the call site in [0, 1): the same point draws the same number."""
        import drjit as dr

        p = self._wpos
        x = dr.sin(p.x * 12.9898 + p.y * 78.233 + p.z * 37.719 + float(site) * 4.581) * 43758.5453
        return x - dr.floor(x)

    def texel(self, image: Any, x: Any, y: Any) -> Any:
        from .images import bsl_texel, bsl_texel_np

        if self.scalar:
            rgb = bsl_texel_np(image.pixels, float(x), float(y))
            return self.m.Array3f64(*(float(c) for c in rgb))
        texels, offsets = self.frame.packed(self.m)
        return bsl_texel(self.m, texels, offsets[id(image)], image.width, image.height, x, y)
