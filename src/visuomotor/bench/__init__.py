"""Benchmarks: suites of scenarios, timing, statistics and reports."""
