"""Files: atomic writes, EXR frames, views and tone mapping to 8-bit, stills, the movie (the lowest layer)."""
