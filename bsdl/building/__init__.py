"""BOOGA's building system: `building` and its fronts, faces, roofs, bottoms and snatches
decomposed into ordinary scene nodes (see building-reference.md)."""

from __future__ import annotations

from .expand import BuildingSpikeError, expand_buildings

__all__ = ["BuildingSpikeError", "expand_buildings"]
