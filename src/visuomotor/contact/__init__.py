"""Contact-rich manipulation (thesis ch. 4): workpiece surfaces and a 50 Hz-stable quasi-static contact model."""

from visuomotor.contact.quasistatic import ContactParams, ContactResult, QuasiStaticContact
from visuomotor.contact.surface import HeightmapSurface, PlanarSurface, random_heightmap

__all__ = ["ContactParams", "ContactResult", "HeightmapSurface", "PlanarSurface", "QuasiStaticContact", "random_heightmap"]
