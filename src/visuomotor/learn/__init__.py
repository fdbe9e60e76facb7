"""Learning components that sit on top of the control stack (they depend on it, never the reverse)."""

from visuomotor.learn.lolimot import LolimotRegressor

__all__ = ["LolimotRegressor"]
