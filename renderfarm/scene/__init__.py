"""A posed scene as Mitsuba sees it: translation to a scene dict, geometry, the backend (variant) choice."""
