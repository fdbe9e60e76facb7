"""visuomotor: vision-guided robot manipulation with machine learning.

Layers (imports run one way, checked by ``tests/test_layout.py``): ``spatial``, ``io``, ``stats`` -> ``camera``,
``features``, ``robots``, ``reporting`` -> ``servo`` (control laws), ``kinematics``, ``vision`` -> ``sim``, ``learn``,
``contact`` -> ``envs``, ``disassembly`` -> ``rl``, ``teleop``, ``perception`` -> ``planning`` -> ``console`` ->
``bench`` -> ``cli``.

Deviation ids (A1–A19) cited in docstrings, examples and reports are those of the documentation's page
"Deviations from the thesis", which states each deviation, its evidence and the option that reproduces the thesis.
"""

__version__ = "0.1.0"

try:  # register the Gymnasium environments (cheap: entry points are strings, nothing heavy is imported)
    from visuomotor import envs as _envs  # noqa: F401
except ImportError:  # pragma: no cover - gymnasium is a dependency; tolerate partial installs
    pass
