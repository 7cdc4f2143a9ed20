"""The Python Mitsuba plugins BOOGA's materials need (registered per variant by `register_plugins`).

BSDF:     `boogaphong`  classic Phong: kd/pi + ks/pi * |R.V|^n / cos(N.L), cosine-sampled
          `boogawhitted` diffuse + mirror + glass whose mirror and glass count only where their ray
                        hits the scene (BOOGA's miss rule; the scene comes from `bind_scene`)
Textures: `boogaplanar` polygonmapper's planar image projection (uv computed from the hit point)
          `boogachecker_texture` BOOGA's 3D cell choice between two child textures (only for the
                        emission of a checker nested in a checker; checkers otherwise use built-ins)
          `boogashader` BSL shader programs (`shader` textures): a lit program's albedo, an unlit
                        one's radiance, a tracing one's opacity (see ShaderChain, materials.bsl.path_host)
Emitter:  `boogaunlit`  an unlit, two-sided surface colour (constant, background, Ka*A)

Matrices travel as strings of 16 numbers (row-major, p' = M @ [x, y, z, 1]) so the dicts stay
plain data. Every method uses drjit operations only, so the same code runs on the scalar variants
(Python floats and bools) and, traced, on the wide llvm/cuda variants. Cost: in llvm variants a
Python plugin is traced once and costs nothing per sample; in scalar variants every call crosses
into Python under the GIL (measured 10-35x slower for the pixels that hit one; see the package
docstring), which is why `bsdf_for(..., python_plugins=False)` exists.
"""

from __future__ import annotations

import math

import numpy as np

# Cell borders are nudged by this (texture units) so that a surface lying exactly on a cell
# plane (a floor at z = 0) falls into one cell instead of flickering between two on float noise.
CELL_NUDGE = 1e-5
# The Phong specular term is divided by cos(N.L) (BOOGA does not weight it by N.L, the integrator
# does); the divisor is clamped so the BRDF stays finite at grazing light (the lobe then fades).
MIN_COS = 0.01
# pdf the unlit emitter reports for directions: huge, so that the path integrator's MIS gives a
# hit after a diffuse or glossy bounce weight ~0 (no glow onto neighbours) while camera rays and
# mirror/glass chains (delta bounces, where no MIS applies) see the full colour.
UNLIT_PDF = 1e20
# Sampling weight of unlit emitters for next-event estimation: ~never chosen next to real lights
# (they return no light when sampled), but not 0, which Mitsuba rejects when they are alone.
UNLIT_SAMPLING_WEIGHT = 1e-6

_REGISTERED: set[str] = set()  # variants whose plugins are registered (Mitsuba keeps them per process)
_CLASSES: dict[str, dict] = {}  # variant -> the plugin classes registered for it


def matrix_string(m: np.ndarray) -> str:
    """A 4x4 matrix as the plugins' `to_texture` string (exact: repr of each float)."""
    return " ".join(repr(float(x)) for x in np.asarray(m, dtype=float).reshape(16))


def parse_matrix(text: str) -> np.ndarray:
    values = [float(x) for x in text.split()]
    if len(values) != 16:
        raise ValueError(f"expected 16 numbers for a 4x4 matrix, got {len(values)}")
    return np.array(values).reshape(4, 4)


def register_plugins() -> None:
    """Register the plugins for the current Mitsuba variant (idempotent)."""
    import mitsuba as mi

    variant = mi.variant()
    if variant is None:
        raise RuntimeError("set a Mitsuba variant (mi.set_variant) before registering the BOOGA plugins")
    if variant in _REGISTERED:
        return
    classes = _define(mi)
    mi.register_bsdf("boogaphong", lambda props: classes["phong"](props))
    mi.register_texture("boogachecker_texture", lambda props: classes["checker_texture"](props))
    mi.register_texture("boogaplanar", lambda props: classes["planar"](props))
    mi.register_emitter("boogaunlit", lambda props: classes["unlit"](props))
    mi.register_bsdf("boogawhitted", lambda props: classes["whitted"](props))
    mi.register_texture("boogashader", lambda props: classes["shader"](props))
    _CLASSES[variant] = classes
    _REGISTERED.add(variant)


class _SceneRef:
    """The loaded scene a `boogawhitted` BSDF casts its miss tests into. The BSDF lives inside
    that scene, so holding the scene makes a reference cycle through C++ that Python's collector
    cannot see (and mi.Scene takes no weak references): `bind_scene` therefore drops the scenes
    that nobody but their own BSDFs holds any more, each time it binds a new one."""

    __slots__ = ("scene",)

    def __init__(self, scene) -> None:  # noqa: ANN001 - a mitsuba Scene
        self.scene = scene


_BOUND: list[_SceneRef] = []  # scenes whose whitted BSDFs hold them (released by bind_scene)
# sys.getrefcount of a bound scene that only its _SceneRef holds: the ref's slot and the call's
# own argument.
_UNUSED_REFCOUNT = 2


def bind_scene(scene) -> None:  # noqa: ANN001 - a mitsuba Scene
    """Let the scene's `boogawhitted` BSDFs test their mirror and refraction rays against it
    (BOOGA's "a secondary ray that misses adds nothing"); without a bound scene they act as if
    every ray hit. Scenes bound before and no longer used elsewhere are released first."""
    import mitsuba as mi

    release_unused_scenes()
    classes = _CLASSES.get(mi.variant())
    if classes is None:
        return
    whitted = [bsdf for shape in scene.shapes() if isinstance(bsdf := shape.bsdf(), classes["whitted"])]
    if whitted:
        ref = _SceneRef(scene)
        _BOUND.append(ref)
        for bsdf in whitted:
            bsdf.scene_ref = ref


def release_unused_scenes() -> None:
    """Free the bound scenes (bind_scene) that nothing but their own BSDFs holds any more."""
    import sys

    for ref in [r for r in _BOUND if sys.getrefcount(r.scene) <= _UNUSED_REFCOUNT]:
        _BOUND.remove(ref)
        ref.scene = None  # breaks the cycle: the scene, its shapes and BSDFs are freed


def _define(mi):  # the mitsuba module of one variant; returns its classes
    import drjit as dr

    def affine(m: np.ndarray, p):  # m @ [p, 1] with plain float coefficients
        r = [[float(x) for x in row] for row in m[:3]]
        return mi.Point3f(r[0][0] * p.x + r[0][1] * p.y + r[0][2] * p.z + r[0][3],
                          r[1][0] * p.x + r[1][1] * p.y + r[1][2] * p.z + r[1][3],
                          r[2][0] * p.x + r[2][1] * p.y + r[2][2] * p.z + r[2][3])

    def linear(m: np.ndarray, v):  # the 3x3 part of m applied to a vector
        r = [[float(x) for x in row] for row in m[:3]]
        return mi.Vector3f(r[0][0] * v.x + r[0][1] * v.y + r[0][2] * v.z,
                           r[1][0] * v.x + r[1][1] * v.y + r[1][2] * v.z,
                           r[2][0] * v.x + r[2][1] * v.y + r[2][2] * v.z)

    def use_even(to_texture: np.ndarray, p):
        """BOOGA's checker: k = floor(2x)+floor(2y)+floor(2z) in texture space; k odd -> `even`."""
        q = affine(to_texture, p)
        k = (dr.floor(2.0 * q.x + CELL_NUDGE) + dr.floor(2.0 * q.y + CELL_NUDGE)
             + dr.floor(2.0 * q.z + CELL_NUDGE))
        return k - 2.0 * dr.floor(0.5 * k) > 0.5

    def zeros(cls):  # dr.zeros cannot build these structs in scalar variants
        return cls() if mi.variant().startswith("scalar") else dr.zeros(cls)

    def pick(mask, a, b):  # dr.select that also takes Python bools
        if isinstance(mask, bool):
            return a if mask else b
        return dr.select(mask, a, b)

    class Phong(mi.BSDF):
        """kd/pi + ks/pi * |R.V|^n / max(cos_o, MIN_COS): with a point light of intensity pi*r0^2*c
        (the translation's calibration) this gives BOOGA's Kd*I*(N.L) + Ks*I*|R.V|^n."""

        def __init__(self, props) -> None:
            mi.BSDF.__init__(self, props)
            self.kd = props.get_texture("kd", 0.0)
            # BOOGA's highlight is not energy-normalised and may exceed 1 (polygonmapper's ks/(1-r));
            # it answers point lights only, so an unbounded ks cannot feed back through bounces.
            self.ks = props.get_unbounded_texture("ks", 0.0)
            self.n = float(props.get("n", 1.0))
            self.absolute = bool(props.get("absolute", True))
            flags = mi.BSDFFlags.DiffuseReflection | mi.BSDFFlags.GlossyReflection | mi.BSDFFlags.FrontSide
            self.m_components = [flags]
            self.m_flags = flags

        def _f(self, si, wo, active):  # the BRDF times cos_o
            cos_i = mi.Frame3f.cos_theta(si.wi)
            cos_o = mi.Frame3f.cos_theta(wo)
            r = mi.Vector3f(-si.wi.x, -si.wi.y, si.wi.z)  # mirror of the view direction
            rv = dr.dot(r, wo)
            rv = dr.abs(rv) if self.absolute else dr.maximum(rv, 0.0)
            if self.n == 0:
                lobe = 1.0
            elif float(self.n).is_integer():
                lobe = dr.power(rv, int(self.n))
            else:
                lobe = dr.power(rv, self.n)
            kd = self.kd.eval(si, active)
            ks = self.ks.eval(si, active)
            value = kd * (dr.inv_pi * cos_o) + ks * (dr.inv_pi * lobe * cos_o / dr.maximum(cos_o, MIN_COS))
            ok = active & (cos_i > 0.0) & (cos_o > 0.0)
            return dr.select(ok, value, 0.0)

        def sample(self, ctx, si, sample1, sample2, active=True):
            wo = mi.warp.square_to_cosine_hemisphere(sample2)
            pdf = mi.warp.square_to_cosine_hemisphere_pdf(wo)
            bs = dr.zeros(mi.BSDFSample3f)
            bs.wo = wo
            bs.pdf = pdf
            bs.eta = 1.0
            bs.sampled_type = mi.UInt32(+mi.BSDFFlags.DiffuseReflection)
            bs.sampled_component = mi.UInt32(0)
            # Only the diffuse part carries indirect light: BOOGA's specular term answers point
            # lights only, and sampling the 1/cos lobe here would add fireflies (measured).
            value = self.kd.eval(si, active)
            ok = active & (pdf > 0.0) & (mi.Frame3f.cos_theta(si.wi) > 0.0) & (mi.Frame3f.cos_theta(wo) > 0.0)
            return bs, dr.select(ok, value, 0.0)

        def eval(self, ctx, si, wo, active=True):
            return self._f(si, wo, active)

        def pdf(self, ctx, si, wo, active=True):
            ok = active & (mi.Frame3f.cos_theta(si.wi) > 0.0) & (mi.Frame3f.cos_theta(wo) > 0.0)
            return dr.select(ok, mi.warp.square_to_cosine_hemisphere_pdf(wo), 0.0)

        def eval_pdf(self, ctx, si, wo, active=True):
            return self.eval(ctx, si, wo, active), self.pdf(ctx, si, wo, active)

        def eval_diffuse_reflectance(self, si, active=True):
            # The albedo AOV (the denoiser's guide) is the view-independent diffuse colour; Mitsuba's
            # default evaluates the BSDF at normal incidence times pi, which adds ks*cos^n and can
            # exceed 1.
            return self.kd.eval(si, active)

        def traverse(self, callback) -> None:
            pass

        def to_string(self) -> str:
            return f"BoogaPhong[n={self.n}, absolute={self.absolute}]"

    class TextureBase(mi.Texture):
        def __init__(self, props) -> None:
            mi.Texture.__init__(self, props)

        def eval_1(self, si, active=True):
            return mi.luminance(self.eval(si, active))

        def eval_3(self, si, active=True):
            return self.eval(si, active)

        def is_spatially_varying(self) -> bool:
            return True

        def traverse(self, callback) -> None:
            pass

    class CheckerTexture(TextureBase):
        def __init__(self, props) -> None:
            TextureBase.__init__(self, props)
            self.to_texture = parse_matrix(props.get("to_texture"))
            self.even = props.get_texture("even", 0.0)
            self.odd = props.get_texture("odd", 0.0)

        def eval(self, si, active=True):
            m = use_even(self.to_texture, si.p)
            return pick(m, self.even.eval(si, active), self.odd.eval(si, active))

        def mean(self) -> float:
            return 0.5 * (self.even.mean() + self.odd.mean())

        def to_string(self) -> str:
            return "BoogaCheckerTexture"

    class Planar(TextureBase):
        """polygonmapper: (u, v) = (p.s, p.t) with s = N x X (or N x Y), t = N x s in texture space,
        rotated by beta, scaled, displaced, wrapped; the image is looked up bilinearly."""

        def __init__(self, props) -> None:
            TextureBase.__init__(self, props)
            from .images import load_rgb

            self.to_texture = parse_matrix(props.get("to_texture"))
            # Normals go through the inverse transpose of the point map.
            self.normal_map = np.linalg.inv(self.to_texture[:3, :3]).T
            normal = props.get("normal", "")
            self.normal = [float(x) for x in normal.split()] if normal else None
            self.xratio = float(props.get("xratio", 1.0))
            self.yratio = float(props.get("yratio", 1.0))
            self.beta = math.radians(float(props.get("beta", 0.0)))
            self.dx = float(props.get("dx", 0.0))
            self.dy = float(props.get("dy", 0.0))
            pixels = load_rgb(props.get("filename"), linear=bool(props.get("srgb", False)))
            self.image = mi.load_dict({"type": "bitmap", "data": mi.TensorXf(pixels), "raw": True,
                                       "filter_type": "bilinear", "wrap_mode": "repeat"})

        def eval(self, si, active=True):
            p = affine(self.to_texture, si.p)
            if self.normal is not None:
                n = dr.normalize(mi.Vector3f(*self.normal))
            else:
                n = dr.normalize(linear(self.normal_map, si.n))
            s = dr.cross(n, mi.Vector3f(1.0, 0.0, 0.0))
            s = pick(dr.squared_norm(s) > 1e-12, s, dr.cross(n, mi.Vector3f(0.0, 1.0, 0.0)))
            t = dr.cross(n, s)
            pv = mi.Vector3f(p.x, p.y, p.z)
            u, v = dr.dot(pv, s), dr.dot(pv, t)
            if self.beta == 0.0:
                u, v = u * self.xratio, v * self.xratio
            else:
                c, sn = math.cos(self.beta), math.sin(self.beta)
                u, v = (u * c - v * sn) * self.xratio, (u * sn + v * c) * self.yratio
            u, v = u + self.dx, v + self.dy
            lookup = dr.zeros(mi.SurfaceInteraction3f)
            # BOOGA's image row 0 is the file's bottom row (booga-shading.md §7.7); a Mitsuba
            # bitmap's v = 0 is its first stored row, the top.
            lookup.uv = mi.Point2f(u - dr.floor(u), 1.0 - (v - dr.floor(v)))
            return self.image.eval(lookup, active)

        def mean(self) -> float:
            return self.image.mean()

        def to_string(self) -> str:
            return "BoogaPlanar"

    class Unlit(mi.Emitter):
        """A surface that shows `radiance` from both sides and lights nothing (see UNLIT_PDF)."""

        def __init__(self, props) -> None:
            mi.Emitter.__init__(self, props)
            self.radiance = props.get_emissive_texture("radiance")
            self.m_flags = mi.EmitterFlags.Surface | mi.EmitterFlags.SpatiallyVarying

        def eval(self, si, active=True):
            return self.radiance.eval(si, active)

        def sample_direction(self, it, sample, active=True):
            ds = zeros(mi.DirectionSample3f)
            ds.p = it.p
            ds.n = mi.Normal3f(0.0, 0.0, 1.0)
            ds.uv = mi.Point2f(0.0, 0.0)
            ds.time = it.time
            ds.pdf = mi.Float(0.0)
            ds.delta = mi.Bool(False)
            ds.d = mi.Vector3f(0.0, 0.0, 1.0)
            ds.dist = mi.Float(1.0)
            return ds, dr.zeros(mi.Color3f)

        def pdf_direction(self, it, ds, active=True):
            return dr.select(active, mi.Float(UNLIT_PDF), 0.0)

        def eval_direction(self, it, ds, active=True):
            return dr.zeros(mi.Color3f)

        def sample_ray(self, time, sample1, sample2, sample3, active=True):
            return zeros(mi.Ray3f), dr.zeros(mi.Color3f)

        def sample_position(self, time, sample, active=True):
            return zeros(mi.PositionSample3f), dr.zeros(mi.Float)

        def pdf_position(self, ps, active=True):
            return dr.zeros(mi.Float)

        def traverse(self, callback) -> None:
            pass

        def to_string(self) -> str:
            return "BoogaUnlit"

    class Whitted(mi.BSDF):
        """BOOGA's whitted: (1-t)(1-r) diffuse + r mirror + t glass, where r (t) counts only when the
        mirror (refracted) ray hits something; a ray that leaves the scene adds nothing and leaves
        the diffuse part undimmed. Weights normalised by their sum (no energy is created). The hit
        tests need the scene the BSDF is in (`bind_scene`); unbound, every ray counts as a hit."""

        def __init__(self, props) -> None:
            mi.BSDF.__init__(self, props)
            self.diffuse = props.get("diffuse")
            self.r = float(props.get("reflectivity", 0.0))
            self.t = float(props.get("transparency", 0.0))
            self.eta = float(props.get("eta", 1.0))
            self.lobes = [self.diffuse]
            self.mirror = props.get("mirror") if self.r > 0.0 else None
            self.glass = props.get("glass") if self.t > 0.0 else None
            self.lobes += [b for b in (self.mirror, self.glass) if b is not None]
            self.scene_ref = None
            self.m_components = [b.flags(i) for b in self.lobes for i in range(b.component_count())]
            flags = 0
            for c in self.m_components:
                flags |= c
            self.m_flags = flags

        def _hits(self, si, d_local, active):
            scene = None if self.scene_ref is None else self.scene_ref.scene
            if scene is None:
                return True
            return scene.ray_test(si.spawn_ray(si.to_world(d_local)), active)

        def weights(self, si, active):
            """(diffuse, mirror, glass) weights at `si` for its incoming direction."""
            r, t = mi.Float(0.0), mi.Float(0.0)
            if self.mirror is not None:
                hit = self._hits(si, mi.Vector3f(-si.wi.x, -si.wi.y, si.wi.z), active)
                r = pick(hit, mi.Float(self.r), mi.Float(0.0))
            if self.glass is not None:
                _, cos_t, _, eta_ti = mi.fresnel(mi.Frame3f.cos_theta(si.wi), self.eta)
                # Total internal reflection spawns no refracted ray (cos_t = 0): no contribution.
                hit = self._hits(si, mi.refract(si.wi, cos_t, eta_ti), active & (cos_t != 0.0))
                t = pick(hit & (cos_t != 0.0), mi.Float(self.t), mi.Float(0.0))
            wd = (1.0 - r) * (1.0 - t)
            total = wd + r + t
            return wd / total, r / total, t / total

        def sample(self, ctx, si, sample1, sample2, active=True):
            wd, wr, wt = self.weights(si, active)
            # One lobe per sample, chosen with probability equal to its weight, so that each lobe's
            # own sample weight (f cos / pdf) is the mixture's.
            bs, value = self.diffuse.sample(ctx, si, sample1 / dr.maximum(wd, 1e-8), sample2, active & (sample1 < wd))
            bs.pdf *= wd  # the other lobes are delta: the mixture's density is the diffuse one's share
            if self.mirror is not None:
                m = active & (sample1 >= wd) & (sample1 < wd + wr)
                bs_m, value_m = self.mirror.sample(ctx, si, (sample1 - wd) / dr.maximum(wr, 1e-8), sample2, m)
                bs, value = pick(m, bs_m, bs), pick(m, value_m, value)
            if self.glass is not None:
                g = active & (sample1 >= wd + wr)
                bs_g, value_g = self.glass.sample(ctx, si, (sample1 - wd - wr) / dr.maximum(wt, 1e-8), sample2, g)
                bs, value = pick(g, bs_g, bs), pick(g, value_g, value)
            return bs, value

        def eval(self, ctx, si, wo, active=True):
            wd, _, _ = self.weights(si, active)
            return wd * self.diffuse.eval(ctx, si, wo, active)  # mirror and glass are delta: 0 here

        def pdf(self, ctx, si, wo, active=True):
            wd, _, _ = self.weights(si, active)
            return wd * self.diffuse.pdf(ctx, si, wo, active)

        def eval_pdf(self, ctx, si, wo, active=True):
            wd, _, _ = self.weights(si, active)
            value, pdf = self.diffuse.eval_pdf(ctx, si, wo, active)
            return wd * value, wd * pdf

        def eval_diffuse_reflectance(self, si, active=True):
            wd, _, _ = self.weights(si, active)
            return wd * self.diffuse.eval_diffuse_reflectance(si, active)

        def traverse(self, callback) -> None:
            pass

        def to_string(self) -> str:
            return f"BoogaWhitted[reflectivity={self.r}, transparency={self.t}, eta={self.eta}]"

    class ShaderTexture(TextureBase):
        """BSL shader programs (`shader` textures) run at the hit: see `shader_chain`. `mode` is what
        the texture gives: "albedo" (the lit colour under the stand-in light, clamped to [0, 1],
        divided by the opacity), "opacity" (1 - the transmission of trace(), grey) or "radiance"
        (an unlit program's colour, not clamped above)."""

        def __init__(self, props) -> None:
            TextureBase.__init__(self, props)
            self.chain = ShaderChain(props.get("chain"))
            self.mode = str(props.get("mode", "albedo"))
            variant = mi.variant()
            self.m = dr.scalar if variant.startswith("scalar") else __import__(mi.Float.__module__, fromlist=["_"])
            self.memo = None if variant.startswith("scalar") else _Memo()
            self.zero = None if variant.startswith("scalar") else dr.opaque(mi.Float, 0.0)

        def eval(self, si, active=True):
            if self.memo is None:  # scalar variants: one point per call, nothing to share or skip
                return mi.Color3f(self.chain.evaluate(self.m, si, self.mode))
            # The value does not depend on `active` (the program runs on every lane), so one
            # evaluation serves every call on the same hit: Mitsuba's path integrator asks twice
            # per bounce (eval_pdf for the light sample, sample for the next direction).
            inputs = (si.p, si.sh_frame.s, si.sh_frame.t, si.sh_frame.n, si.wi, si.t)
            value = self.memo.get(inputs)
            if value is None:
                value = self.memo.put(inputs, self._run(si))
            return value

        def _run(self, si):  # noqa: ANN001, ANN202
            """The program on the hits of `si` (0 where it holds no hit). It runs inside a symbolic
            conditional on the hits: Mitsuba calls a scene's only BSDF directly, without testing
            that any lane of a packet needs it, so on its own the program would run for every
            packet of every bounce, the rays that left the scene included (measured: three times
            the work on planet). The LLVM backend branches around an `if` whose packet has no
            active lane. The mask is the hits, not `active`: eval_pdf and sample pass different
            masks, and both must be able to use the one evaluation."""

            def shaded(si):  # noqa: ANN001, ANN202
                return mi.Color3f(self.chain.evaluate(self.m, si, self.mode))

            # Not a literal 0 for the misses: where a program's colour has a literal 0 component,
            # drjit 1.5 took the two equal literals for an unchanged variable and used the one
            # rendered inside the `else` block after the `if` (LLVM: "Instruction does not
            # dominate all uses"; checkers). An opaque 0 is a variable of its own.
            zero = self.zero
            return dr.if_stmt(args=(si,), cond=si.is_valid(), true_fn=shaded,
                              false_fn=lambda si: mi.Color3f(zero, zero, zero), mode="symbolic", label="boogashader")

        def mean(self) -> float:
            return 0.5

        def to_string(self) -> str:
            return f"BoogaShader[{self.mode}: {', '.join(s.program.file for s in self.chain.steps)}]"

    return {"phong": Phong, "checker_texture": CheckerTexture, "planar": Planar,
            "unlit": Unlit, "whitted": Whitted, "shader": ShaderTexture}


class _Memo:
    """The last value a texture computed, keyed on the identity of the JIT variables it read (their
    indices). Inside Mitsuba's symbolic loops and calls the loop body is traced once, and a second
    evaluation on the same hit within that trace gets the variables the first one recorded
    instead of recording the whole program again. The inputs are held with the value, so their
    indices cannot be given to other variables while the entry lives; any new variable (the next
    bounce's trace, the next frame) misses and replaces it."""

    __slots__ = ("inputs", "key", "value")

    def __init__(self) -> None:
        self.key, self.inputs, self.value = None, None, None

    @staticmethod
    def _key(inputs: tuple) -> tuple[tuple, list] | None:
        """(the variables' indices, new references to them) or None where one is not a JIT variable."""
        import drjit as dr

        indices, held = [], []
        for x in _leaves(dr, inputs):
            index = getattr(x, "index", 0)
            if not index:  # not a JIT variable (or an unset one): no identity to key on
                return None
            indices.append(index)
            # A copy of the array object references the same variable; the interaction's own
            # members may be views that Mitsuba overwrites later, which would free the variable.
            held.append(type(x)(x))
        return tuple(indices), held

    def get(self, inputs: tuple):  # noqa: ANN201 - the texture's value type
        key = self._key(inputs)
        return self.value if key is not None and key[0] == self.key else None

    def put(self, inputs: tuple, value):  # noqa: ANN001, ANN201
        key = self._key(inputs)
        self.key, self.inputs = (None, None) if key is None else key
        self.value = value
        return value


def _leaves(dr, inputs: tuple) -> list:  # noqa: ANN001 - drjit
    """The flat JIT arrays of a tuple of drjit 3-vectors and flat arrays."""
    out = []
    for x in inputs:
        if dr.depth_v(x) > 1:
            out.extend(x[i] for i in range(len(x)))
        else:
            out.append(x)
    return out


class _Step:
    __slots__ = ("program", "frame")

    def __init__(self, program, frame) -> None:  # noqa: ANN001 - a bsl.Compiled, a bsl.path_host.PathFrame
        self.program, self.frame = program, frame


class ShaderChain:
    """The `shader` textures that decide a surface's colour, in order, with the colour handed to the
    first (the background, or the diffuse colour of the texture before them): JSON made by
    `materials.mapping` (keys: start, lit, srgb, steps: [{path, arguments, search, loc, to_object,
    to_texture, centre}]). Programs are loaded (compiled once per process) when the plugin is."""

    def __init__(self, text: str) -> None:
        import json

        from bsdl.errors import Loc

        from .bsl import load_program
        from .bsl.path_host import PathFrame

        data = json.loads(text)
        self.start = [float(c) for c in data["start"]]
        self.lit, self.srgb = bool(data["lit"]), bool(data["srgb"])
        self.steps = []
        for s in data["steps"]:
            loc = Loc(*s["loc"]) if s.get("loc") else None
            program = load_program(s["path"], s["arguments"], used_at=loc, search=s["search"])
            frame = PathFrame(parse_matrix(s["to_object"]), parse_matrix(s["to_texture"]), s["centre"],
                              program.images)
            self.steps.append(_Step(program, frame))
        self.traces = any(s.program.traces for s in self.steps)

    def colour(self, m, si, traced: float):  # noqa: ANN001, ANN201 - drjit namespace, interaction -> m.Array3f
        import drjit as dr

        from .bsl.path_host import ConstantMap, PathHost

        wpos, wnorm = m.Array3f64(si.p), m.Array3f64(si.sh_frame.n)
        d = si.to_world(si.wi)  # towards the ray's origin
        eye = wpos + m.Array3f64(d) * m.Float64(si.t)
        rdir = -m.Array3f64(d)
        col = m.Array3f(*self.start)
        for step in self.steps:
            # The normal in object coordinates: object -> world's transpose (MapTransforms.normal_to_object).
            onorm = (dr.normalize(ConstantMap(m, step.frame.rows[1]).transposed(wnorm)) if step.frame.object_transformed
                     else wnorm)
            host = PathHost(m, step.frame, wpos, wnorm, onorm, traced)
            col = step.program.run(host, col, wpos, wnorm, eye, rdir)
        return col

    def evaluate(self, m, si, mode: str):  # noqa: ANN001, ANN201
        """The texture value of `mode` (ShaderTexture) at the hits of `si`, as m.Array3f."""
        import drjit as dr

        black = self.colour(m, si, 0.0)
        if self.traces:
            white = self.colour(m, si, 1.0)
            difference = white - black
            t = dr.clip((difference.x + difference.y + difference.z) * (1.0 / 3.0), 0.0, 1.0)
        else:
            t = 0.0
        if mode == "opacity":
            o = 1.0 - t
            return m.Array3f(o, o, o)
        if mode == "radiance":
            value = dr.maximum(black, 0.0)
        else:
            value = dr.clip(black / dr.maximum(1.0 - t, 1e-6), 0.0, 1.0) if self.traces else dr.clip(black, 0.0, 1.0)
        if self.srgb:  # the colours are sRGB-encoded values, like the scene's (materials.colours)
            value = dr.select(value <= 0.04045, value / 12.92,
                              dr.power((dr.maximum(value, 0.04045) + 0.055) / 1.055, 2.4))
        return value
