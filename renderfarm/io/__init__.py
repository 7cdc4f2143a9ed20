"""Files: atomic writes, EXR frames, tone mapping to 8-bit, the movie (the lowest layer)."""
