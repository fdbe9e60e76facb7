"""visuomotor: vision-guided robot manipulation with machine learning.

Layers (data flows one way):
``spatial`` -> ``camera`` -> ``features`` -> ``servo`` (control laws) -> ``kinematics`` / ``robots``
-> ``sim`` -> ``bench`` / ``cli``.
"""

__version__ = "0.1.0"

try:  # register the Gymnasium environments (cheap: entry points are strings, nothing heavy is imported)
    from visuomotor import envs as _envs  # noqa: F401
except ImportError:  # pragma: no cover - gymnasium is a dependency; tolerate partial installs
    pass
