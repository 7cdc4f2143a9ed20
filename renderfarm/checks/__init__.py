"""Checks of rendered output: golden images, statistical comparison, the pytest plugin, the gallery."""
