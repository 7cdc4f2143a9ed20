"""render-anim's rendering side, in layers; each imports only the layers below it:

    io/      atomic files, EXR, tone mapping, the movie (knows nothing of scenes)
    scene/   posed scene -> Mitsuba scene description: translation, geometry, the backend
    frame/   one frame: path tracing, denoising, compositing, the quality presets
    farm/    many frames: the render job, frame specs and names, manifest, executors, progress
    checks/  golden images, statistical checks, the pytest plugin, the corpus gallery
    cli.py   the command line (options -> RenderJob -> events -> exit status)

`errors` (RenderError) and `versions` sit beside them and may be imported from any layer.
"""

from .errors import RenderError
from .versions import __version__

__all__ = ["RenderError", "__version__"]
