"""BSDL materials (matte, phong, whitted, ...) mapped to Mitsuba BSDF dicts (later issue)."""
