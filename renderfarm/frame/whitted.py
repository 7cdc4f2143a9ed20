"""The whitted integrator: the original raytracer's pixel (booga-shading.md), vectorised in drjit.

Mitsuba casts the rays (camera, shadow, mirror and refraction rays); everything else is BOOGA's and
runs here on whole ray batches: the camera rays of §2 (one pixel off the symmetric position, one
ray per pixel at --spp 1, jittered within the pixel beyond), the normals of §4, the texture tree
of §5 (checkers with their signed border blend), the lights of §6 (colour x luminance, no falloff,
binary shadow rays only where BOOGA casts them), the materials of §7 and the secondary rays of §8,
which recurse level by level: a batch of rays is intersected, its hits expanded into the leaf
textures that colour them (with their checker weights), the whitted leaves spawn the next level's
rays, and only once that level has answered which of them hit something is the parent's diffuse
part dimmed ((1 - kt)(1 - kr) applies to rays that hit, §7.4).

Geometry and hit points are float64 (BOOGA's doubles), colours float32 like its Color class, in
BOOGA's order of operations; every step is a gather or a scatter to distinct places and a pixel's
samples are summed block by block in their order, so a frame is bit-identical whenever it is
rendered. Per-frame values (camera, lights) enter as opaque arrays, so a worker compiles
each kernel once and reuses it for every frame of a scene.

What a per-hit program (a shader) needs is here: `Hits` (position, normal, incidence), `light`
and `visible` per point light (shadowed or not), and `trace`, which returns the colour seen along
any batch of rays, recursing with BOOGA's depth limit.
"""

from __future__ import annotations

import copy
from dataclasses import replace
from typing import Any

import numpy as np

from renderfarm.errors import RenderError
from renderfarm.scene import booga as B

from .lanes import Affine, Hits, Rays, put, take, upload

EPSILON = 1e-5  # BOOGA's EPSILON: tolerances of normals, refraction and the shadow test
CHECKER_BORDER = float(np.float32(0.002))  # α of §7.5, a float constant widened
MIN_WEIGHT = 0.05  # a whitted ray is not spawned below this weight (§8)
MAX_SPAWN_DEPTH = 4  # nor from a ray deeper than this: camera rays are depth 1
MAX_CHECKER_NESTING = 16
MAX_CONTINUATIONS = 8  # casts past sphere polyhedra a ray may need


def _module(mi):  # noqa: ANN001, ANN202 - the drjit array namespace of the active variant
    import drjit as dr

    variant = mi.variant()
    if variant.startswith("llvm_ad"):
        return dr.llvm.ad
    if variant.startswith("cuda_ad"):
        return dr.cuda.ad
    raise RenderError(f"the whitted integrator needs the llvm or cuda backend, not {variant} "
                      "(install a libLLVM >= 17: `make setup` does)")


class Geometry:
    """A frame's tables on the device and its Mitsuba scene (for ray casts)."""

    def __init__(self, scene: B.BoogaScene, mi) -> None:  # noqa: ANN001
        import drjit as dr

        self.mi, self.dr, self.m = mi, dr, _module(mi)
        m = self.m
        self.scene = scene
        self.mitsuba = B.load_geometry(scene, mi)
        mesh = scene.mesh
        self.face_prim = upload(m.UInt, scene.mesh_prim)
        self.mesh_faces = upload(m.UInt, None if mesh is None else mesh.faces)
        self.mesh_positions = upload(m.Float, None if mesh is None else mesh.positions)
        self.mesh_normals = None if mesh is None or mesh.normals is None else upload(m.Float, mesh.normals)
        # Which primitive and texture kinds the frame has: code for the others is left out of its
        # kernels (a frame has the kernels of its scene, so they are still compiled once).
        self.prim_kinds = {int(k) for k in np.unique(scene.prim_kind)}
        self.texture_kinds = {int(k) for k in np.unique(scene.textures["kind"])}
        self.prim_kind = upload(m.UInt, scene.prim_kind)
        self.prim_texture = upload(m.UInt, scene.prim_texture)
        self.prim_to_local = upload(m.Float64, scene.prim_to_local)
        self.prim_params = upload(m.Float64, scene.prim_params)
        self.prim_normalise = upload(m.Bool, scene.prim_normalise)
        t = scene.textures
        self.tex_kind = m.UInt(t["kind"])
        self.tex_ambient = m.Float(t["ambient"].ravel())
        self.tex_diffuse = m.Float(t["diffuse"].ravel())
        self.tex_specular = m.Float(t["specular"].ravel())
        self.tex_scalars = m.Float(t["scalars"].ravel())
        self.tex_children = m.UInt(t["children"].ravel())
        self.tex_to_texture = m.Float64(t["to_texture"].ravel())
        self.tex_extra = m.Float64(t["extra"].ravel())
        self.texels = m.Float(t["texels"])
        self.programs = scene.programs  # BSL programs (materials.bsl.Compiled), by shader record
        self.shader_records = m.Float64(t["shaders"].ravel())
        self.shader_images: dict[int, Any] = {}  # id(image) -> its texels on the device
        # A checker in world coordinates: BOOGA's hit points on its cell planes come out exact
        # there (no matrix to round through), as ours do after snapping.
        self.tex_untransformed = m.Bool(np.all(t["to_texture"] == np.eye(4)[:3], axis=(1, 2)))
        self._set_lights(scene.lights)

    def with_view(self, camera: B.Camera, lights: B.Lights) -> Geometry:
        """This geometry seen through another camera and lit by other lights (the Mitsuba scene
        and the tables shared): a static scene's next frame."""
        other = copy.copy(self)
        other.scene = replace(self.scene, camera=camera, lights=lights)
        other._set_lights(lights)
        return other

    def _set_lights(self, lights: B.Lights) -> None:
        # Opaque: a literal would be compiled into the kernels, and a moving light recompile them.
        self.lights = [(self._vec64(lights.positions[i]), self._vec32(lights.intensities[i]),
                        self.dr.opaque(self.m.Float64, float(lights.radii[i])))
                       for i in range(len(lights.radii))]
        self.ambient = self._vec32(lights.ambient)

    def _vec64(self, v: np.ndarray) -> Any:
        return self.m.Array3f64(*(self.dr.opaque(self.m.Float64, float(x)) for x in v))

    def _vec32(self, v: np.ndarray) -> Any:
        return self.m.Array3f(*(self.dr.opaque(self.m.Float, float(x)) for x in v))


class GeometryMemo:
    """The last frame's geometry, reused while only the camera and the lights change (a static
    scene, or its frames between animations): the Mitsuba scene (its BVH: 0.55 s for the bike's
    350,000 faces) and the tables are built once. Keyed exactly, like translate's scenery memo:
    the same shape records (the same object), bit-identical matrices, light spheres and settings."""

    def __init__(self) -> None:
        self._records: tuple | None = None  # held, so that `is` cannot meet a reused id
        self._items: list[int] = []
        self._key: tuple | None = None
        self._geometry: Geometry | None = None

    def geometry(self, posed: Any, settings: Any, mi) -> Geometry:  # noqa: ANN001 - a PosedScene, RenderSettings
        """The frame's Geometry, from the last one's where nothing but camera and lights changed."""
        records = posed.shape_records
        if self._records is not records:
            # The items the geometry depends on: the shapes' and their textures' owners' (not the
            # camera's or the lights', which may move without changing it).
            self._items = sorted({r[2] for r in records} | {r[3][1] for r in records if r[3] is not None})
        key = (posed.item_worlds[self._items].tobytes(), settings.quality, mi.variant(),
               tuple((s.to_world.tobytes(), tuple(s.position), s.radius) for s in posed.light_spheres))
        if self._geometry is not None and self._records is records and self._key == key:
            return self._geometry.with_view(B.booga_camera(posed, settings), B.booga_lights(posed))
        self._geometry = Geometry(B.booga_scene(posed, settings), mi)
        self._records, self._key = records, key
        return self._geometry


class _Frame:
    """One render over a frame's geometry (a batch of camera rays and everything they spawn)."""

    def __init__(self, geo: Geometry) -> None:
        self.geo, self.dr, self.m, self.mi = geo, geo.dr, geo.m, geo.mi
        self.on_cell_plane: Any = None  # per camera hit: on a checker's cell plane
        self.camera_on_cell_plane: Any = None  # per camera ray: its hit lies on a checker's cell plane

    # ------------------------------------------------------------------ one recursion level

    def trace(self, rays: Rays, depth: int, incoming: Any) -> tuple[Any, Any]:
        """(hit, colour) of a batch of rays of `depth` (camera rays 1) whose textures start from
        the colour `incoming` (§5): the colour of what each ray hits, 0 where it hits nothing.
        Whitted mirrors and refractions recurse through it; so can a per-hit program's `trace`."""
        dr, m, geo = self.dr, self.m, self.geo
        o, d = rays.origin, rays.direction
        count = dr.width(o.x)
        # BOOGA ignores hits nearer than 1e-5; in float32 that is below the resolution of the
        # coordinates, so secondary rays start a few ulps of |P| along their direction instead.
        start = (1.0 + dr.max(dr.abs(o))) * 3e-6 + EPSILON if depth > 1 else dr.full(m.Float64, 0.0, count)
        hit, t, prim, face, u, v = self.cast(o, d, start, None, dr.full(m.Bool, True, count), depth == 1)
        colour = dr.zeros(m.Array3f, count)
        index = dr.compress(hit)
        if dr.width(index) == 0:
            return hit, colour
        prim = dr.gather(m.UInt, prim, index)
        oh, dh = take(dr, o, index), take(dr, d, index)
        flat_n, smooth_n = self.mesh_normals(dr.gather(m.UInt, face, index), dr.gather(m.Float, u, index),
                                             dr.gather(m.Float, v, index))
        hit_point, normal = self.surface(prim, oh, dh, dr.gather(m.Float64, t, index), flat_n, smooth_n)
        h = Hits(hit_point, normal, oh, dh, dr.gather(m.Float, rays.weight, index), prim)
        if dr.width(incoming) > 1:
            incoming = take(dr, incoming, index)  # one start colour per ray (a mapper's mirror)
        shaded = self.shade(h, dr.gather(m.UInt, geo.prim_texture, prim), depth, incoming)
        put(dr, colour, shaded, index)
        if depth == 1:
            self.camera_on_cell_plane = dr.full(m.Bool, False, count)
            dr.scatter(self.camera_on_cell_plane, self.on_cell_plane, index)
        return hit, colour

    def cast(self, o: Any, d: Any, start: Any, maxt: Any, active: Any, coherent: bool = False) -> tuple:
        """The nearest hit beyond `start` (and before `maxt`, if given) along each active ray:
        (hit, t, primitive, face, barycentric u, v). A sphere's polyhedron only says where to look
        (renderfarm.scene.booga._bounding_sphere): its hit is solved exactly, and a ray that passes
        the polyhedron but misses the sphere is cast on."""
        dr, m, mi, geo = self.dr, self.m, self.mi, self.geo
        count = dr.width(o.x)
        hit = dr.full(m.Bool, False, count)
        t = dr.full(m.Float64, dr.inf, count)
        prim, face = dr.zeros(m.UInt, count), dr.zeros(m.UInt, count)
        u, v = dr.zeros(m.Float, count), dr.zeros(m.Float, count)
        again = m.Bool(active)
        for _ in range(MAX_CONTINUATIONS):
            if not dr.any(again):
                break
            ray = mi.Ray3f(mi.Point3f(m.Array3f(o + d * start)), mi.Vector3f(m.Array3f(d)))
            if maxt is not None:
                ray = mi.Ray3f(ray, m.Float(dr.maximum(maxt - start, 0.0)))
            # Preliminary: distance, face and barycentrics only. Evaluated at once, so the
            # traversal runs in one kernel (each output evaluated on its own would repeat it).
            pi = geo.mitsuba.ray_intersect_preliminary(ray, m.Bool(coherent), again)
            found = again & (pi.t < dr.inf)
            hit_face, hit_uv, hit_t = m.UInt(pi.prim_index), m.Array2f(pi.prim_uv), m.Float(pi.t)
            dr.eval(found, hit_face, hit_uv, hit_t)
            face_prim = dr.gather(m.UInt, geo.face_prim, hit_face, found)
            t_mesh = start + m.Float64(hit_t)
            sphere = found & (dr.gather(m.UInt, geo.prim_kind, face_prim, found) == B.SPHERE)
            t_exact, exact = self.sphere_hit(face_prim, o, d, start, sphere)
            accept = found & (~sphere | exact)
            if maxt is not None:
                accept &= dr.select(sphere, t_exact < maxt, True)
            hit |= accept
            t = dr.select(accept, dr.select(sphere, t_exact, t_mesh), t)
            prim = dr.select(accept, face_prim, prim)
            face = dr.select(accept, hit_face, face)
            u, v = dr.select(accept, hit_uv.x, u), dr.select(accept, hit_uv.y, v)
            again = sphere & ~exact
            start = dr.select(again, t_mesh + (1.0 + dr.abs(t_mesh)) * 1e-6, start)
            dr.eval(hit, t, prim, face, u, v, again, start)
        return hit, t, prim, face, u, v

    def mesh_normals(self, face: Any, u: Any, v: Any) -> tuple[Any, Any]:
        """(face normal, interpolated vertex normal) of the merged mesh at a hit: the normals of
        the primitives BOOGA decomposes (polyextrude faces, curves' tubes, patches)."""
        dr, m, geo = self.dr, self.m, self.geo
        corners = [dr.gather(m.UInt, geo.mesh_faces, face * 3 + k) for k in range(3)]
        p0, p1, p2 = (dr.gather(m.Array3f, geo.mesh_positions, c) for c in corners)
        flat = dr.normalize(m.Array3f64(dr.cross(p1 - p0, p2 - p0)))
        if geo.mesh_normals is None:
            return flat, flat
        n0, n1, n2 = (m.Array3f64(dr.gather(m.Array3f, geo.mesh_normals, c)) for c in corners)
        w = m.Float64(u), m.Float64(v)
        return flat, dr.normalize((1.0 - w[0] - w[1]) * n0 + w[0] * n1 + w[1] * n2)

    def sphere_hit(self, prim: Any, o: Any, d: Any, start: Any, active: Any) -> tuple[Any, Any]:
        """(t, found) of the nearest intersection beyond `start` of each ray with its primitive's
        true sphere, in float64 in the sphere's own coordinates (an ellipsoid in the world's)."""
        dr, m, geo = self.dr, self.m, self.geo
        to_local = Affine(dr, m, geo.prim_to_local, prim, active)
        centre = m.Array3f64(*(dr.gather(m.Float64, geo.prim_params, prim * B.PARAMS + k, active) for k in range(3)))
        radius = dr.gather(m.Float64, geo.prim_params, prim * B.PARAMS + 3, active)
        ol, dl = to_local.point(o) - centre, to_local.vector(d)
        a = dr.squared_norm(dl)
        b = dr.dot(ol, dl)
        # |ol|^2 - r^2 as (|ol| - r)(|ol| + r): no cancellation for a small sphere far away.
        length = dr.norm(ol)
        c = (length - radius) * (length + radius)
        disc = b * b - a * c
        root = dr.sqrt(dr.maximum(disc, 0.0))
        q = -(b + dr.copysign(root, b))  # the numerically stable pair of roots
        t0, t1 = q / a, c / q
        near, far = dr.minimum(t0, t1), dr.maximum(t0, t1)
        t = dr.select(near > start, near, far)
        return t, active & (disc >= 0.0) & (t > start) & (a > 0.0)

    # ------------------------------------------------------------------ the hit record (§4)

    def surface(self, prim: Any, o: Any, d: Any, t: Any, flat_n: Any, smooth_n: Any) -> tuple[Any, Any]:
        """The hit point (planes: intersected again in float64) and BOOGA's normal there."""
        dr, m, geo = self.dr, self.m, self.geo
        to_local = Affine(dr, m, geo.prim_to_local, prim)
        param = [dr.gather(m.Float64, geo.prim_params, prim * B.PARAMS + k) for k in range(B.PARAMS)]
        vec = [m.Array3f64(param[k], param[k + 1], param[k + 2]) for k in range(0, B.PARAMS, 3)]
        kind = dr.gather(m.UInt, geo.prim_kind, prim)
        # Planes: Mitsuba's float32 distance leaves a hit on z = 0 some 1e-7 off the plane, and
        # that decides checker cells there (§7.5): intersect the primitive's plane (its normal and
        # a point of it, vec[0] and vec[1]) again in float64.
        o_local, d_local = to_local.point(o), to_local.vector(d)
        denom = dr.dot(vec[0], d_local)
        t_plane = dr.dot(vec[0], vec[1] - o_local) / denom
        refine = (kind == B.PLANE) & (dr.abs(denom) > 1e-12) & (dr.abs(t_plane - t) < 1e-3 * (1.0 + t))
        t = dr.select(refine, t_plane, t)
        p = o + d * t
        n_local = self._local_normal(kind, to_local.point(p), vec, param)
        world = to_local.transposed(n_local)  # the inverse transpose of the local-to-world map
        normalise = dr.gather(m.Bool, geo.prim_normalise, prim)
        world = dr.select(normalise, dr.normalize(world), world)
        world = dr.select(kind == B.MESH_FLAT, flat_n, dr.select(kind == B.MESH_SMOOTH, smooth_n, world))
        return p, world

    def _local_normal(self, kind: Any, p: Any, vec: list, param: list) -> Any:
        """§4.1's normal functions in the primitive's own coordinates: each kind the frame has
        computed for every hit, the hit's own chosen (a kind the frame lacks costs nothing)."""
        dr, m = self.dr, self.m
        out = vec[0]  # PLANE: the unit normal
        for k in sorted(self.geo.prim_kinds & _NORMALS.keys()):
            out = dr.select(kind == k, _NORMALS[k](dr, m, p, vec, param), out)
        return out

    # ------------------------------------------------------------------ textures (§5, §7)

    def leaves(self, node: Any, p: Any) -> tuple[Any, Any, list, Any]:
        """The leaf textures of each hit's texture tree as records (hit index, leaf node), the
        checker steps that made them (`blend` undoes them in order: a checker chooses one child,
        or in its border band both, §7.5) and per hit whether it lies on a cell plane."""
        dr, m, geo = self.dr, self.m, self.geo
        hit = dr.arange(m.UInt, dr.width(node))
        on_plane = dr.full(m.Bool, False, dr.width(node))  # per hit: on a checker's cell plane
        steps: list = []
        for _ in range(MAX_CHECKER_NESTING):
            if B.CHECKER not in geo.texture_kinds:
                return hit, node, steps, on_plane
            kind = dr.gather(m.UInt, geo.tex_kind, node)
            checker = kind == B.CHECKER
            if not dr.any(checker):
                return hit, node, steps, on_plane
            ph = take(dr, p, hit)
            tcs = Affine(dr, m, geo.tex_to_texture, node).point(ph)
            a = [tcs.x, tcs.y, tcs.z]
            cells, border = m.UInt(0), m.Float64(0.0)
            found = m.Bool(False)
            for x in a:
                # A coordinate within float noise of a cell plane is on it (§13: BOOGA computes
                # exactly 0 for an untransformed plane there; float32 geometry does not).
                snapped = dr.round(2.0 * x) * 0.5
                # Within float32's noise of a cell plane, BOOGA's own last bits decide the cell.
                noisy = checker & ~dr.gather(m.Bool, geo.tex_untransformed, node)
                dr.scatter(on_plane, True, hit, noisy & (dr.abs(x - snapped) <= 1e-5 * dr.maximum(1.0, dr.abs(x))))
                x = dr.select(dr.abs(x - snapped) <= 1e-9 * dr.maximum(1.0, dr.abs(x)), snapped, x)
                q = dr.select(x >= 0.0, x - dr.floor(x), 1.0 + (x - dr.ceil(x)))
                cells += dr.select(q >= 0.5, m.UInt(1), m.UInt(0))
                alpha = CHECKER_BORDER
                mid = (q > 0.5 - alpha) & (q < 0.5 + alpha)
                v = dr.select(mid, q - 0.5, dr.select(q < alpha, q, dr.select(q > 1.0 - alpha, 1.0 - q, 0.0)))
                applies = ~found & (mid | (q < alpha) | (q > 1.0 - alpha))
                border = dr.select(applies, v, border)
                found |= applies
            even_child = dr.gather(m.UInt, geo.tex_children, node * 2)
            odd_child = dr.gather(m.UInt, geo.tex_children, node * 2 + 1)
            odd_cells = (cells & 1) == 1
            chosen = dr.select(odd_cells, even_child, odd_child)  # s odd -> `even` (BOOGA's naming)
            other = dr.select(odd_cells, odd_child, even_child)
            w = m.Float((0.5 / CHECKER_BORDER) * border)
            blend = checker & (border != 0.0)
            # Two slots per record: the first the chosen (or unchanged) texture, the second the
            # other cell's, kept only in a border band.
            slot = dr.arange(m.UInt, 2 * dr.width(node))
            src, second = slot >> 1, (slot & 1) == 1
            keep = ~second | dr.gather(m.Bool, blend, src)
            slot = dr.compress(keep)
            src, second = slot >> 1, (slot & 1) == 1
            is_checker, is_blend = dr.gather(m.Bool, checker, src), dr.gather(m.Bool, blend, src)
            wk = dr.gather(m.Float, w, src)
            new_node = dr.select(is_checker, dr.select(second, dr.gather(m.UInt, other, src), dr.gather(m.UInt, chosen, src)),
                                 dr.gather(m.UInt, node, src))
            factor = dr.select(is_blend, dr.select(second, 1.0 - wk, wk), m.Float(1.0))
            steps.append((dr.width(node), src, second, factor))
            hit, node = dr.gather(m.UInt, hit, src), new_node
        raise RenderError(f"checkers nested deeper than {MAX_CHECKER_NESTING} levels")

    def blend(self, colour: Any, steps: list) -> Any:
        """The leaves' colours folded back up the checker steps of `leaves`: a checker's colour is
        its chosen child's, or C_S f32(w) + C_O f32(1 - w) in the band (BOOGA's order)."""
        dr, m = self.dr, self.m
        for count, src, second, factor in reversed(steps):
            parent = dr.zeros(m.Array3f, count)
            put(dr, parent, colour * factor, src, ~second)  # first slots: one per parent
            chosen = take(dr, parent, src)
            put(dr, parent, chosen + colour * factor, src, second)  # then the other cell's
            colour = parent
        return colour

    def shade(self, h: Hits, root: Any, depth: int, incoming: Any) -> Any:
        """The colour of each hit: its leaf textures lit (§6, §7), whitted leaves recursing (§7.4),
        checkers blended."""
        dr, m, geo = self.dr, self.m, self.geo
        rec_hit, node, steps, on_plane = self.leaves(root, h.p)
        if depth == 1:
            self.on_cell_plane = on_plane
        p, nrm = take(dr, h.p, rec_hit), take(dr, h.n, rec_hit)
        e, d = take(dr, h.e, rec_hit), take(dr, h.d, rec_hit)
        kind = dr.gather(m.UInt, geo.tex_kind, node)
        ka = dr.gather(m.Array3f, geo.tex_ambient, node)
        kd = dr.gather(m.Array3f, geo.tex_diffuse, node)
        ks = dr.gather(m.Array3f, geo.tex_specular, node)
        specpow = m.Float64(dr.gather(m.Float, geo.tex_scalars, node * 4))
        kr = dr.gather(m.Float, geo.tex_scalars, node * 4 + 1)
        kt = dr.gather(m.Float, geo.tex_scalars, node * 4 + 2)
        eta = m.Float64(dr.gather(m.Float, geo.tex_scalars, node * 4 + 3))
        whitted, mapper = kind == B.WHITTED, kind == B.MAPPER
        view = dr.normalize(e - p)
        diffuse, shadowed = m.Array3f(0.0), m.Array3f(0.0)
        specular, shadowed_specular = m.Array3f(0.0), m.Array3f(0.0)
        kinds = geo.texture_kinds
        for position, intensity, radius in geo.lights:
            lit, cos, to_light = self.light(p, nrm, position)
            diffuse += dr.select(lit, intensity * cos, 0.0)
            if kinds & {B.WHITTED, B.MAPPER}:  # the textures that cast shadow rays (§6.3)
                visible = lit & self.visible(p, position, radius, lit & (whitted | mapper))
                shadowed += dr.select(visible, intensity * cos, 0.0)
            if kinds & {B.PHONG, B.MAPPER}:  # the textures with a highlight
                mirror = 2.0 * m.Float64(cos) * nrm - to_light
                base = dr.abs(dr.dot(mirror, view))
                lobe = intensity * m.Float(dr.select(specpow == 0.0, 1.0, dr.power(base, specpow)))
                specular += dr.select(lit, lobe, 0.0)
                if B.MAPPER in kinds:
                    shadowed_specular += dr.select(visible, lobe, 0.0)
        ambient = ka * geo.ambient
        if dr.width(incoming) > 1:
            incoming = take(dr, incoming, rec_hit)
        weight = dr.gather(m.Float, h.weight, rec_hit)
        (hit_t, c_t), (hit_r, c_r) = self.secondary(whitted, depth, p, nrm, d, kr, kt, eta, weight)
        # §7.4 in its order: ambient, the refraction, the reflection (each only if it hit
        # something, then dimming the diffuse part), the shadowed diffuse.
        mixed = ambient + dr.select(hit_t, c_t * kt, 0.0)
        mixed = mixed + dr.select(hit_r, c_r * kr, 0.0)
        f = dr.select(hit_t, 1.0 - kt, m.Float(1.0))
        f = dr.select(hit_r, f * (1.0 - kr), f)
        colour = dr.select(kind == B.CONSTANT, kd, incoming)
        colour = dr.select(kind == B.LIGHT, m.Array3f(1.0), colour)
        colour = dr.select(kind == B.MATTE, ambient + kd * diffuse, colour)
        colour = dr.select(kind == B.PHONG, ambient + kd * diffuse + ks * specular, colour)
        colour = dr.select(whitted, mixed + kd * shadowed * f, colour)
        if B.MAPPER in kinds and dr.any(mapper):
            colour = dr.select(mapper, self.mapped(node, p, nrm, d, ambient, shadowed, shadowed_specular, kr, depth,
                                                   mapper), colour)
        if B.SHADER in kinds:
            from .whitted_shaders import shade_programs

            colour = shade_programs(self, h, rec_hit, node, kind == B.SHADER, colour, incoming, depth)
        return self.blend(colour, steps)

    def mapped(self, node: Any, p: Any, nrm: Any, d: Any, ambient: Any, shadowed: Any, shadowed_specular: Any,
               kr: Any, depth: int, active: Any) -> Any:
        """A polygonmapper's colour (§7.7): the image texel times the shadowed diffuse light plus
        the ambient term; with reflectivity, blended with what its mirror ray sees (from the
        colour so far: a miss keeps it) and its shadowed highlight added."""
        dr, m = self.dr, self.m
        colour = ambient + self.texel(node, p, nrm) * shadowed
        reflect = active & (kr > 0.0)
        if depth > MAX_SPAWN_DEPTH or not dr.any(reflect):
            return colour
        index = dr.compress(reflect)
        dh, nh = take(dr, d, index), take(dr, nrm, index)
        # D - 2 (D.N) N; no weight limit for these rays, their weight starts at 1 again.
        rays = Rays(take(dr, p, index), dr.normalize(dh - 2.0 * dr.dot(dh, nh) * nh),
                    dr.full(m.Float, 1.0, dr.width(index)))
        start = take(dr, colour, index)
        hit, seen = self.trace(rays, depth + 1, start)
        mirrored = dr.zeros(m.Array3f, dr.width(kr))
        put(dr, mirrored, dr.select(hit, seen, start), index)
        return dr.select(reflect, (1.0 - kr) * colour + kr * mirrored + dr.gather(m.Array3f, self.geo.tex_specular, node)
                         * shadowed_specular, colour)

    def texel(self, node: Any, p: Any, nrm: Any) -> Any:
        """The mapper's filtered texel at P (§7.7 steps 1-4, its top-row quirk included)."""
        dr, m, geo = self.dr, self.m, self.geo
        x = [dr.gather(m.Float64, geo.tex_extra, node * B.EXTRA + k) for k in range(B.EXTRA)]
        po = Affine(dr, m, geo.tex_to_texture, node).point(p)
        no = m.Array3f64(*(x[12 + c] * nrm.x + x[15 + c] * nrm.y + x[18 + c] * nrm.z for c in range(3)))  # W^T N
        no = dr.select(x[21] != 0.0, no, dr.normalize(no))
        n0 = dr.select(x[8] != 0.0, m.Array3f64(x[5], x[6], x[7]), no)
        tiny = lambda v: (dr.abs(v.x) < EPSILON) & (dr.abs(v.y) < EPSILON) & (dr.abs(v.z) < EPSILON)  # noqa: E731
        s_axis = dr.cross(n0, m.Array3f64(1.0, 0.0, 0.0))
        s_axis = dr.select(tiny(s_axis), dr.cross(n0, m.Array3f64(0.0, 1.0, 0.0)), s_axis)
        flat = tiny(n0)
        s_axis = dr.select(flat, m.Array3f64(1.0, 0.0, 0.0), s_axis)
        t_axis = dr.select(flat, m.Array3f64(0.0, 1.0, 0.0), dr.cross(n0, s_axis))
        u, v = dr.dot(po, s_axis), dr.dot(po, t_axis)
        plain = dr.abs(x[2]) < EPSILON
        cb, sb = dr.cos(x[2]), dr.sin(x[2])
        u, v = (dr.select(plain, u * x[0], (u * cb - v * sb) * x[0]), dr.select(plain, v * x[0], (u * sb + v * cb) * x[1]))
        width, height = x[10], x[11]

        def wrap(a: Any) -> Any:
            return dr.select(a >= 0.0, a - dr.trunc(a), a - dr.trunc(a) + 1.0)

        fx_all, fy_all = wrap(u + x[3]) * width, wrap(v + x[4]) * height
        i = dr.clip(dr.trunc(fx_all), 0.0, width - 1.0)
        j = dr.clip(dr.trunc(fy_all), 0.0, height - 1.0)
        fx, fy = fx_all - dr.trunc(fx_all), fy_all - dr.trunc(fy_all)
        delta = 0.01
        has_x = (fx < 0.5 - delta) | (fx > 0.5 + delta)
        has_y = (fy < 0.5 - delta) | (fy > 0.5 + delta)
        i2 = dr.select(fx < 0.5 - delta, dr.maximum(i - 1.0, 0.0), dr.minimum(i + 1.0, width - 1.0))
        j2 = dr.select(fy < 0.5 - delta, dr.maximum(j - 1.0, 0.0), dr.minimum(j + 1.0, height - 1.0))
        j2 = dr.select(~has_x & (fy < 0.5 - delta), height - 1.0, j2)  # BOOGA's quirk: the top row
        smooth = lambda t: t * t * (3.0 - 2.0 * t)  # noqa: E731
        wx = dr.select(has_x, smooth(dr.abs(0.5 - fx)), 0.0)
        wy = dr.select(has_y, smooth(dr.abs(0.5 - fy)), 0.0)
        base = m.UInt(x[9])

        def at(ii: Any, jj: Any) -> Any:
            return m.Array3f64(dr.gather(m.Array3f, geo.texels, base + m.UInt(jj * width + ii)))

        mixed = ((1.0 - wy) * (1.0 - wx) * at(i, j) + wy * (1.0 - wx) * at(i, j2)
                 + (1.0 - wy) * wx * at(i2, j) + wy * wx * at(i2, j2))
        return m.Array3f(mixed)

    def light(self, p: Any, nrm: Any, position: Any) -> tuple[Any, Any, Any]:
        """(lit: the light is on the normal's side, cosα = f32(N•L), L) of a point light (§6.2)."""
        to_light = self.dr.normalize(position - p)
        cos = self.m.Float(self.dr.dot(nrm, to_light))
        return cos > 0.0, cos, to_light

    def visible(self, p: Any, position: Any, radius: Any, active: Any) -> Any:
        """§6.3's shadow test where `active`: a ray from the light towards P, ignoring the light's
        own sphere (1.01 r), blocked by anything nearer than P (a tolerance of float32's
        resolution at that distance instead of BOOGA's 1e-5)."""
        dr, m = self.dr, self.m
        away = p - position
        dist = dr.norm(away)
        direction = away / dist
        start = 1.01 * radius
        reach = dist - start - (1e-4 + 1e-5 * dist)
        test = active & (dist > radius) & (reach > 0.0)
        hit = self.cast(position + m.Float64(0.0) * dist, direction, m.Float64(start) + m.Float64(0.0) * dist,
                        start + dr.maximum(reach, 0.0), test)[0]
        return ~(test & hit)

    def secondary(self, whitted: Any, depth: int, p: Any, nrm: Any, d: Any, kr: Any, kt: Any, eta: Any,
                  weight: Any) -> tuple[tuple[Any, Any], tuple[Any, Any]]:
        """The whitted leaves' refraction and mirror rays (§8), traced one level deeper from black:
        ((hit, colour) refracted, (hit, colour) reflected) per leaf; no hit where no ray was spawned
        (the depth and weight limits, total internal reflection)."""
        dr, m = self.dr, self.m
        count = dr.width(whitted)
        none = (dr.full(m.Bool, False, count), dr.zeros(m.Array3f, count))
        if depth > MAX_SPAWN_DEPTH or B.WHITTED not in self.geo.texture_kinds or not dr.any(whitted):
            return none, none
        c = -dr.dot(d, nrm)
        facing = dr.select(c < 0.0, -nrm, nrm)
        c = dr.abs(c)
        k = 1.0 - eta * eta * (1.0 - c * c)
        refract = whitted & (kt > 0.0) & (weight * kt >= MIN_WEIGHT) & (k >= EPSILON)
        reflect = whitted & (kr > 0.0) & (weight * kr >= MIN_WEIGHT)
        if not dr.any(refract | reflect):
            return none, none
        refracted = dr.normalize(eta * d + (eta * c - dr.sqrt(dr.maximum(k, 0.0))) * facing)
        reflected = dr.normalize(d + 2.0 * c * facing)
        # Two slots per leaf, refraction first, compressed to the rays that are spawned.
        slot = dr.arange(m.UInt, 2 * count)
        src, second = slot >> 1, (slot & 1) == 1
        slot = dr.compress(dr.select(second, dr.gather(m.Bool, reflect, src), dr.gather(m.Bool, refract, src)))
        src, second = slot >> 1, (slot & 1) == 1
        k_of = dr.select(second, dr.gather(m.Float, kr, src), dr.gather(m.Float, kt, src))
        rays = Rays(take(dr, p, src), dr.select(second, take(dr, reflected, src), take(dr, refracted, src)),
                    dr.gather(m.Float, weight, src) * k_of)
        hits, colours = self.trace(rays, depth + 1, m.Array3f(0.0))  # a whitted ray starts from black
        out = []
        for which in (~second, second):
            hit, colour = dr.full(m.Bool, False, count), dr.zeros(m.Array3f, count)
            dr.eval(hit, colour)  # the targets at once, so the scatters below run in one kernel (lanes.put)
            dr.scatter(hit, hits, src, which)
            dr.scatter(colour, colours, src, which)
            out.append((hit, colour))
        return out[0], out[1]


def _sphere_normal(dr, m, p: Any, vec: list, param: list) -> Any:  # noqa: ANN001 - drjit, its namespace
    return dr.normalize(p - vec[0])


def _box_normal(dr, m, p: Any, vec: list, param: list) -> Any:  # noqa: ANN001
    """The strictly nearest of the six planes (the first of equal ones), away from the other corner."""
    a, b = vec[0], vec[1]
    best, box = dr.abs(p.x - a.x), m.Array3f64(dr.sign(a.x - b.x), 0.0, 0.0)
    for dist, n in ((dr.abs(p.x - b.x), m.Array3f64(dr.sign(b.x - a.x), 0.0, 0.0)),
                    (dr.abs(p.y - a.y), m.Array3f64(0.0, dr.sign(a.y - b.y), 0.0)),
                    (dr.abs(p.y - b.y), m.Array3f64(0.0, dr.sign(b.y - a.y), 0.0)),
                    (dr.abs(p.z - a.z), m.Array3f64(0.0, 0.0, dr.sign(a.z - b.z))),
                    (dr.abs(p.z - b.z), m.Array3f64(0.0, 0.0, dr.sign(b.z - a.z)))):
        nearer = dist < best
        best, box = dr.select(nearer, dist, best), dr.select(nearer, n, box)
    return box


def _cylinder_normal(dr, m, p: Any, vec: list, param: list) -> Any:  # noqa: ANN001
    """The caps' normals within EPSILON of the ends (open cylinders too), else radial."""
    a, b = vec[0], vec[1]
    axis = b - a
    z = dr.dot(p - a, axis) / dr.dot(axis, axis)
    return dr.normalize(dr.select(z >= 1.0 - EPSILON, axis, dr.select(z < EPSILON, -axis, (p - a) - z * axis)))


def _cone_normal(dr, m, p: Any, vec: list, param: list) -> Any:  # noqa: ANN001
    """(x z, y z, -(x^2 + y^2)) in the canonical cone (vec[0] apex, vec[1] unit axis to the large
    end, H, R, small-end fraction d), mapped back; the caps' normals near the ends and on the axis."""
    apex, u, height, radius, small = vec[0], vec[1], param[6], param[7], param[8]
    q = p - apex
    along = dr.dot(q, u)
    zc = along / height
    rho = q - along * u
    rho2 = dr.squared_norm(rho)
    side = (zc / radius) * (rho / radius) - (rho2 / (radius * radius)) / height * u
    return dr.normalize(dr.select((zc > 1.0 - EPSILON) | (rho2 == 0.0), u, dr.select(zc < small + EPSILON, -u, side)))


def _torus_normal(dr, m, p: Any, vec: list, param: list) -> Any:  # noqa: ANN001
    """Away from the tube's centre circle (vec[0] centre, vec[1] unit axis, swept radius)."""
    qt = p - vec[0]
    radial = qt - dr.dot(qt, vec[1]) * vec[1]
    rl = dr.norm(radial)
    return dr.normalize(dr.select(rl > 0.0, qt - param[6] * radial / rl, qt))


def _smooth_triangle_normal(dr, m, p: Any, vec: list, param: list) -> Any:  # noqa: ANN001
    """The clamped barycentric blend of the vertex normals, not renormalised."""
    v0, v1, v2, n0, n1, n2 = vec
    ng = dr.cross(v1 - v0, v2 - v0)
    area = dr.squared_norm(ng)
    b0 = dr.clip(dr.dot(dr.cross(v1 - p, v2 - p), ng) / area, 0.0, 1.0)
    b1 = dr.clip(dr.dot(dr.cross(v2 - p, v0 - p), ng) / area, 0.0, 1.0)
    b2 = dr.clip(1.0 - b0 - b1, 0.0, 1.0)
    return b0 * n0 + b1 * n1 + b2 * n2


_NORMALS = {B.SPHERE: _sphere_normal, B.BOX: _box_normal, B.CYLINDER: _cylinder_normal, B.CONE: _cone_normal,
            B.TORUS: _torus_normal, B.SMOOTH_TRIANGLE: _smooth_triangle_normal}


def camera_rays(geo: Geometry, seed: int, spp: int) -> Rays:
    """§2's rays: perspective ones leave the eye towards pixel x at (x - W/2 - 0.5) steps,
    orthographic ones leave (x - W/2) steps off the eye along n; y counts up from the bottom row.
    With more than one sample per pixel they are jittered uniformly over the pixel's square
    around that position (a per-frame seed: a re-render gives the same picture)."""
    dr, m = geo.dr, geo.m
    cam = geo.scene.camera
    width, height = cam.width, cam.height
    count = width * height * spp
    index = dr.arange(m.UInt, count)
    pixel = index // spp
    x = m.Float64(pixel % width)
    y = m.Float64(height - 1 - pixel // width)
    if spp > 1:
        # The seed opaque like the camera: each frame's own seed must not compile a new kernel.
        rng = m.PCG32(count, dr.opaque(m.UInt64, seed & 0xFFFFFFFF), dr.arange(m.UInt64, count))
        x += rng.next_float64() - 0.5
        y += rng.next_float64() - 0.5
    forward, step_u, step_v, eye = (geo._vec64(v) for v in (cam.forward, cam.step_u, cam.step_v, cam.eye))
    if cam.orthographic:
        origin = eye + (x - width / 2.0) * step_u + (y - height / 2.0) * step_v
        direction = forward + m.Float64(0.0) * x
    else:
        origin = eye + m.Float64(0.0) * x
        direction = dr.normalize(forward + (x - width / 2.0 - 0.5) * step_u + (y - height / 2.0 - 0.5) * step_v)
    return Rays(origin, direction, dr.full(m.Float, 1.0, count))


def render(geo: Geometry, seed: int, spp: int) -> np.ndarray:
    """One render of `spp` samples per pixel: (H, W, 4) float32, premultiplied colour of what the
    camera rays hit and their coverage as alpha (the background is composited afterwards, so a
    missed pixel is exactly the background)."""
    return _render(geo, seed, spp)[0]


def cell_border_mask(geo: Geometry) -> np.ndarray:
    """(H, W) bool: the pixels whose camera ray (at --spp 1) hits a surface lying on a checker's
    cell plane, where the last bits of the hit point decide the cell (§7.5): the original's
    rounding noise there cannot be reproduced, so comparisons with its pictures mask them."""
    cam = geo.scene.camera
    return _render(geo, 0, 1)[1].reshape(cam.height, cam.width)


def _render(geo: Geometry, seed: int, spp: int) -> tuple[np.ndarray, np.ndarray]:
    """The image of `render` and, per camera ray, whether it lies on a checker's cell plane."""
    cam = geo.scene.camera
    frame = _Frame(geo)
    rays = camera_rays(geo, seed, spp)
    hit, colour = frame.trace(rays, 1, geo._vec32(np.asarray(cam.background, dtype=np.float32)))
    dr, m = geo.dr, geo.m
    size = cam.width * cam.height
    # A pixel's samples are consecutive rays, summed by blocks (each block in order, by one
    # thread: the same sums at every render).
    rgba = np.empty((4, size), dtype=np.float64)
    summed = [dr.block_sum(c, spp) for c in (colour.x, colour.y, colour.z, m.Float(hit))] if spp > 1 else \
        [colour.x, colour.y, colour.z, m.Float(hit)]
    dr.eval(*summed)
    for c, channel in enumerate(summed):
        rgba[c] = channel.numpy()
    image = np.ascontiguousarray((rgba / spp).astype(np.float32).T).reshape(cam.height, cam.width, 4)
    on_plane = frame.camera_on_cell_plane
    border = np.zeros(size * spp, dtype=bool) if on_plane is None else np.asarray(on_plane.numpy(), dtype=bool)
    return image, border.reshape(size, spp).any(axis=1)
