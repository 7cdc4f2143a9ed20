"""BSDL materials (BOOGA "textures") mapped to Mitsuba 3 BSDF dicts. Knows nothing of files, scenes or the CLI.

API
    register_plugins()                      the Python plugins for the current variant (idempotent)
    bsdf_for(material, background, ambient=None, *, python_plugins=True, srgb=False) -> dict
    split_emitter(bsdf) -> (bsdf, emitter | None)
    bind_scene(scene)                       after loading: whitted BSDFs test their rays against it
    release_unused_scenes()                 free bound scenes nothing else holds (bind_scene does it too)
    material_key(material) -> tuple         shapes with equal keys can share one BSDF / one merged mesh
    ambient_radiance([(luminance, colour), ...]) -> [r, g, b] | None
    fallback_reason(material) -> str | None a warning for materials rendered only approximately
    range_warnings(material) -> [str]       one warning per texture whose reflectances are clamped
    srgb_to_linear(values) -> ndarray       the sRGB curve's decoding (colours as colour-picker values)
    linear_colour(colour, srgb) -> [r, g, b] a BSDL colour as the renderer's value (decoded when srgb)

Contract with the translation
    * Lights are calibrated by the caller: a point light of BOOGA illumination c becomes a Mitsuba
      `point` of intensity pi * r0^2 * c, so that a BRDF of kd/pi gives kd * c * (N.L) at r0.
    * Unlit colours are emission: when `bsdf_for` returns a dict holding EMITTER_KEY
      ("__emitter__"), pop it (`split_emitter`) and put it on the shape as its "emitter". The
      BSDF part is then black diffuse (constant, no material) or the material's own BSDF (Ka*A).
      The emitter is `boogaunlit`: two-sided, seen by camera rays and through mirrors and glass,
      but lighting nothing: it is never light-sampled, and after a diffuse or glossy bounce the
      path integrator's MIS weights it ~0 (it reports a huge direction pdf). That is BOOGA's
      Whitted model: constant colours and ambient terms are never gathered by diffuse surfaces.
    * Do not set the path integrator's `hide_emitters`: it hides every directly seen emitter,
      these included. Use no `constant` environment either: BOOGA's background is only what camera
      rays that miss show (never reflected, refracted or lighting), so composite the camera
      background over the film's alpha (`hdrfilm` with pixel_format "rgba"; rgb is premultiplied:
      pixel = rgb + (1 - alpha) * background).
    * Shapes are one-sided in Mitsuba; wrap BSDFs of open surfaces in `twosided` if wanted.
    * Call `bind_scene(scene)` on every loaded scene (the translation's `load` does): whitted
      mirrors need it for BOOGA's miss rule, and unbound they act as if every ray hit.
    * Values Mitsuba's BSDFs refuse are clamped (`range_warnings` says so, once per texture):
      reflectances (kd of matte, phong, whitted, the fallback grey) to [0, 1], whitted's and
      polygonmapper's reflectivity and transparency to [0, 1] (the parser already refuses others),
      a refractionIndex <= 0 to 1. Emission (constant, Ka*A, the background) and the Phong ks
      (an unnormalised lobe that answers point lights only) are never clamped: BSDL allows
      `matte { diffuse [1,.5,3]; }`, and a constant brighter than white stays brighter.
    * `srgb=True` (the path tracer's reading, README "Colours in the path tracer"): material
      colours and polygonmapper images are sRGB-encoded values, decoded to linear ones (after the
      clamp; the curve maps [0, 1] onto itself); `background` and `ambient` are used as given.

Mapping (BOOGA formulas in reference 10; I = light colour x luminance, A = sum of ambient lights)
    no material   BOOGA paints such objects in the camera background colour, unlit: emission =
                  background, black BSDF.
    constant C    emission = C, black BSDF: the colour exactly, whatever the lights.
    ambient Ka    Ka*A on matte, phong, whitted and polygonmapper is emission Ka*A (pass A =
                  ambient_radiance(...) as `ambient`): BOOGA's ambient term exactly (unlit,
                  unoccluded). Not a `constant` environment emitter: that gives kd*A with
                  occlusion instead of Ka*A, is noisy at low spp, needs hide_emitters (which
                  would hide constant surfaces) and lights everything with the background.
    matte         `diffuse` with reflectance kd.
    phong         `boogaphong` (Python): f = kd/pi + ks/pi * |R.V|^n / max(N.L, 0.01), so a
                  calibrated light gives Kd*I*(N.L) + Ks*I*|R.V|^n exactly as BOOGA (the specular
                  term is not weighted by N.L). The absolute value is BOOGA's quirk and is kept: at
                  low specpow it adds a bright rim where the light grazes the silhouette from the
                  viewer's side (the corpus' specpow 5 materials show it). specpow 0 (the prototype
                  default) makes the term the constant Ks*I on every lit point, as in BOOGA.
                  Sampling is cosine and carries only kd: the specular term answers point lights
                  only, as in BOOGA, and sampling its 1/cos lobe added visible fireflies.
                  Why not `roughplastic` (Beckmann alpha = sqrt(2/(n+2))): the corpus uses strong
                  ks (0.6-1) at specpow 5-30 (molecules: specular [1,1,1], specpow 30);
                  roughplastic's Fresnel-weighted coat peaks at 0.80 where BOOGA's highlight reaches
                  kd + ks = 1.71 (measured: kd (.7,.3,.3),
                  ks 1, specpow 30, calibrated light), and at specpow 5 it merely darkens
                  the sphere. Energy-normalised blends cannot reach ks at low n either. No
                  specular: plain `diffuse` (same BRDF, built-in).
    whitted       weights of BOOGA's (1-t)(1-r)*Kd-lit + r*C_r + t*C_t, normalised by their sum
                  1 + r*t so that no energy is created: wd = (1-r)(1-t)/S diffuse kd, wr = r/S
                  `conductor` (material none: a perfect mirror), wt = t/S `dielectric` with
                  int_ior = refractionIndex (physical: Fresnel reflection, 1/n when leaving, where
                  BOOGA uses n both ways). r = 1 is an exact mirror, t = 1 with index 1 passes light
                  unchanged. No highlight: as in BOOGA. BOOGA's miss rule, "a mirror or refraction
                  ray that leaves the scene adds nothing and leaves the diffuse term undimmed" (the
                  bike's white mirror floor): `boogawhitted` (Python) casts the point's mirror ray
                  and refracted ray (a shadow-ray test into the bound scene) and counts r (t) only
                  where it hits something, so a mirror that sees nothing is its plain diffuse, and
                  the weights still sum to 1. Per point and view direction, the same in sample,
                  eval and pdf; it costs one or two ray tests per whitted hit (measured on the
                  bike: README). Total internal reflection counts as no refracted ray, as in BOOGA;
                  BOOGA's weight limit (kr < 0.05 spawns no ray) is not reproduced. Built-ins
                  (python_plugins=False): nested `blendbsdf`s with the fixed weights; with no
                  environment a missing mirror ray then brings black and the diffuse stays dimmed.
    checker       BOOGA's solid checker: with (x, y, z) the point in the checker's texture space,
                  p_tex = inverse(owner_to_world @ T) @ p_world (T the material transforms down to
                  the checker: a `scale [.1,.1,.1]` makes 10x smaller checks), k = floor(2x) +
                  floor(2y) + floor(2z): k even -> `odd`, k odd -> `even`. Built-ins only (fast in
                  every variant): a `blendbsdf` of the two cell BSDFs whose weight is a `volume`
                  texture over a 2x2x2 `gridvolume` (nearest, repeat) placed in texture space; the
                  cells may be any material. Cell borders are nudged by 1e-5 so a surface lying on
                  a cell plane (floor at z = 0) does not flicker; BOOGA's 0.002 border blend is not
                  reproduced (antialiasing does that job). A missing side shows the background.
                  Per-cell emission (a constant or Ka*A cell) is an rgb gridvolume; a checker
                  inside a checker uses the `boogachecker_texture` Python texture for it.
    texture list  and several textures on one object: BOOGA applies them in order and each
                  overwrites the colour, so the last one wins (lists are flattened, their
                  transforms composed). A polygonmapper without a readable image is a no-op
                  (BOOGA passes the colour through), so the one before it wins.
    polygonmapper colour T*sum(I*N.L) (+ Ka*A): `diffuse` with the `boogaplanar` Python
                  texture, which projects in texture space (owner space): N = the `normal`
                  parameter or the surface normal, s = N x X (N x Y if zero), t = N x s,
                  (u, v) = (p.s, p.t), times xratio (beta = 0) or rotated by beta and scaled by
                  (xratio, yratio), plus the displacement, wrapped, bilinear. v runs up the image
                  from its bottom row (booga-shading.md §7.7; the whitted integrator has the
                  original's texel filter too). Image codes
                  (byte/255) are decoded from sRGB like the scene's colours. Reflectivity r > 0:
                  blend (1-r) lit part + r mirror, and the lit part gets Ks*|R.V|^n (Phong, ks /
                  (1-r) to undo the blend); without reflectivity `specular` does nothing (as BOOGA).
                  Mesh UVs are not used: the translation merges meshes, and the projection of a
                  curved surface is not linear in its vertices.
    shader        .bsl programs (`boogashader`, README "Shader programs in the path tracer"):
                  a lit program's colour under a white light along the normal, no highlights,
                  is a `diffuse` albedo; an unlit one is an unlit emitter over black; trace()
                  makes a `mask` of opacity 1 - t (t from running it with trace black and
                  white). The object's shader textures run in order from the background (or
                  the diffuse colour of the texture before them). Always the Python texture
                  (scalar too). A missing program: mid-grey, and `fallback_reason` says so,
                  as it reports the programs' warnings.

Differences that materials cannot remove: Mitsuba shadows every light (BOOGA's matte and phong
have no shadows); the path integrator adds diffuse interreflection (limit it with max_depth).

Cost (2-core VM, one run each, 128x128, 64 spp, a sphere filling a third of the frame on a floor;
render seconds up to the numpy image; timings vary by about 30 %):
                                          llvm_ad_rgb   scalar_rgb
    diffuse (built-in)                       0.15          0.62
    phong: boogaphong (Python)               0.26         14.8
    phong: roughplastic (built-in)           0.26          0.40
    checker: blendbsdf + volume (built-in)   0.21          0.34
    Ka*A: boogaunlit (Python)                0.23          5.1
    Ka*A: area (built-in)                    0.28          0.32
    polygonmapper: boogaplanar (Python)      0.22         44.8
In llvm a Python plugin is traced once and costs nothing per sample. In scalar every call enters
Python under the GIL (a do-nothing Python BSDF alone costs 7.5 s there), so `python_plugins=False`
gives built-ins only: phong -> roughplastic (above), boogaunlit -> one-sided `area` emitter (it
lights neighbours through indirect bounces), polygonmapper -> diffuse of the image's mean colour
(only a checker's emission inside a checker keeps its Python texture). material_key is unchanged.
"""

from .colours import linear_colour, srgb_to_linear
from .mapping import (
    EMITTER_KEY,
    ambient_radiance,
    bsdf_for,
    fallback_reason,
    material_key,
    range_warnings,
    split_emitter,
)
from .plugins import bind_scene, register_plugins, release_unused_scenes

__all__ = ["EMITTER_KEY", "ambient_radiance", "bind_scene", "bsdf_for", "fallback_reason", "material_key",
           "linear_colour", "range_warnings", "register_plugins", "release_unused_scenes", "split_emitter", "srgb_to_linear"]
