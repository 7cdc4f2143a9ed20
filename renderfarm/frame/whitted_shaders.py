"""BSL programs on the whitted integrator's hits: what the original's `shader` texture does
(bsl-reference.md §1, §7): the program runs on every hit whose leaf texture it is, with the
shading context of that hit, and its `Col` is the colour.

The integrator is the program's host (materials.bsl.Host): its lights and shadow test serve the
lighting built-ins, its `trace` the program's rays (one level deeper, from the program's `Col`,
which is also what a miss returns), and the shader's record (renderfarm.scene.booga) the
transforms between world, object and texture coordinates. A batch's hits are grouped by program:
each program runs once per recursion level over all of its hits."""

from __future__ import annotations

from typing import Any

import numpy as np

from materials.bsl.compiler import MapTransforms
from renderfarm.scene import booga as B

from .lanes import Affine, Hits, Rays, put, take

MAX_TRACE_DEPTH = 4  # a program's trace() from a ray deeper than this returns Col (§9.4)


def shade_programs(frame: Any, h: Hits, rec_hit: Any, node: Any, shader: Any, colour: Any, incoming: Any,
                   depth: int) -> Any:
    """`colour` (per leaf record) with the records whose leaf is a shader coloured by their
    programs; `incoming` is each record's start colour (one for all where it has width 1)."""
    dr, m, geo = frame.dr, frame.m, frame.geo
    records = dr.compress(shader)
    if dr.width(records) == 0:
        return colour
    if len(geo.programs) == 1:
        groups = [(0, records)]  # the common case: no need to read the records' programs back
    else:
        program_of = dr.gather(m.Float64, geo.shader_records,
                               dr.gather(m.UInt, node, records) * B.SHADER_RECORD + B.SHADER_PROGRAM)
        ids = np.asarray(program_of.numpy(), dtype=np.int64)
        groups = [(int(pid), records if (ids == pid).all() else dr.gather(m.UInt, records,
                                                                          m.UInt(np.nonzero(ids == pid)[0])))
                  for pid in np.unique(ids)]
    for pid, chosen in groups:
        program = geo.programs[pid]
        hits = h.subset(dr, dr.gather(m.UInt, rec_hit, chosen))
        nodes = dr.gather(m.UInt, node, chosen)
        start = m.Array3f(incoming) + dr.zeros(m.Array3f, dr.width(chosen)) if dr.width(incoming) == 1 \
            else take(dr, incoming, chosen)
        if program.reads_col:
            start = _incoming_colour(frame, hits, nodes, start, depth)
        host = WhittedHost(frame, hits, nodes, depth)
        if depth == 1:
            # RDir of a camera ray is made lazily from the hit (§7.2), which differs from the
            # ray's direction in the last bits.
            rdir = host.ops.normalize(hits.p - hits.e)
        else:
            rdir = hits.d
        shaded = program.run(host, start, hits.p, hits.n, hits.e, rdir)
        put(dr, colour, shaded, chosen)
    return colour


def _incoming_colour(frame: Any, hits: Hits, nodes: Any, start: Any, depth: int) -> Any:
    """What the textures before the program left (its children[0]: PASS where none)."""
    dr, m, geo = frame.dr, frame.m, frame.geo
    before = dr.gather(m.UInt, geo.tex_children, nodes * 2)
    saved = frame.on_cell_plane  # the nested shade must not replace the camera hits' record of it
    try:
        return frame.shade(hits, before, depth, start)
    finally:
        frame.on_cell_plane = saved


class WhittedHost(MapTransforms):
    """materials.bsl.Host over a batch of the whitted integrator's hits (its transforms from the
    node record's four maps: MapTransforms)."""

    def __init__(self, frame: Any, hits: Hits, nodes: Any, depth: int) -> None:
        from materials.bsl.values import Ops

        self.frame, self.hits, self.depth = frame, hits, depth
        dr, m, geo = frame.dr, frame.m, frame.geo
        self.dr, self.m = dr, m
        self.ops = Ops(m)
        self.lights = geo.lights
        self.ambient = geo.ambient
        base = nodes * B.SHADER_RECORD

        def field(k: int) -> Any:
            return dr.gather(m.Float64, geo.shader_records, base + k)

        # world -> object, object -> world, object -> texture, texture -> object
        self._maps = [Affine(dr, m, geo.shader_records, nodes, first=base + B.SHADER_MAPS + 12 * k) for k in range(4)]
        self._centre = m.Array3f64(*(field(B.SHADER_CENTRE + k) for k in range(3)))
        self.object_transformed = field(B.SHADER_FLAGS) != 0.0
        self.texture_transformed = field(B.SHADER_FLAGS + 1) != 0.0

    def centre(self) -> Any:
        return self._centre

    def getnormal(self, p: Any, active: Any) -> Any:
        """The hit primitive's normal function at p (given in the owner's coordinates), in the
        owner's coordinates; a tessellated primitive's own normal where it has no function."""
        frame, dr, m, geo = self.frame, self.dr, self.m, self.frame.geo
        prim = self.hits.prim
        world_point = self.from_object(p)
        to_local = Affine(dr, m, geo.prim_to_local, prim)
        params = [dr.gather(m.Float64, geo.prim_params, prim * B.PARAMS + k) for k in range(B.PARAMS)]
        vec = [m.Array3f64(params[k], params[k + 1], params[k + 2]) for k in range(0, B.PARAMS, 3)]
        kind = dr.gather(m.UInt, geo.prim_kind, prim)
        world = to_local.transposed(frame._local_normal(kind, to_local.point(world_point), vec, params))
        world = dr.select((kind == B.MESH_FLAT) | (kind == B.MESH_SMOOTH), self.hits.n, world)
        local = self.normal_to_object(world)
        return dr.select(self.object_transformed, dr.normalize(local), local)

    # ------------------------------------------------------------------ the scene

    def visible(self, p: Any, position: Any, radius: Any, active: Any) -> Any:
        return self.frame.visible(p, position, radius, active)

    def trace(self, origin: Any, direction: Any, col: Any, active: Any) -> Any:
        """The colour along each active ray, one level deeper, starting from (and on a miss
        keeping) the program's Col."""
        dr, m = self.dr, self.m
        if self.depth > MAX_TRACE_DEPTH:
            return col
        count = dr.width(col) if dr.width(col) > 1 else dr.width(origin)
        mask = dr.full(m.Bool, True, count) if active is True else m.Bool(active)
        index = dr.compress(mask)
        if dr.width(index) == 0:
            return col
        result = m.Array3f64(col) + dr.zeros(m.Array3f64, count)  # Col per point: the start and a miss's colour
        start64 = take(dr, result, index)
        rays = Rays(take(dr, origin, index), take(dr, direction, index), dr.full(m.Float, 1.0, dr.width(index)))
        hit, seen = self.frame.trace(rays, self.depth + 1, m.Array3f(start64))
        put(dr, result, dr.select(hit, m.Array3f64(seen), start64), index)
        return result

    def random(self, site: int) -> Any:
        """A per-point stream per call site (the original's single drand48 stream follows the
        shading order, which a parallel render has not): the same numbers at every render."""
        dr, m = self.dr, self.m
        count = dr.width(self.hits.p.x)
        rng = m.PCG32(count, dr.opaque(m.UInt64, 0x853C49E6748FEA9B + site), dr.arange(m.UInt64, count))
        return rng.next_float64()

    def texel(self, image: Any, x: Any, y: Any) -> Any:
        """§9.7's sampling of `image` (materials.bsl.Image) at (x, y)."""
        from materials.bsl.images import bsl_texel

        geo = self.frame.geo
        texels = geo.shader_images.get(id(image))
        if texels is None:
            texels = geo.shader_images[id(image)] = (self.m.Float(np.ascontiguousarray(image.pixels).ravel()), image)
        return bsl_texel(self.m, texels[0], 0, image.width, image.height, x, y)

