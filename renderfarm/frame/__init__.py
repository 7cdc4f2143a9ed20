"""One frame: path-trace a posed scene, denoise, composite the background, write its EXR; the presets."""
