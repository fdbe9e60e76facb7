"""Re-export of :mod:`visuomotor.stats` (the statistics helpers moved to the package root so that every layer
can use them without importing the benchmarks)."""

from visuomotor.stats import describe, rate_with_ci, wilson_interval  # noqa: F401
