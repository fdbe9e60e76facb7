"""visuomotor: vision-guided robot manipulation with machine learning.

Layers (data flows one way):
``spatial`` -> ``camera`` -> ``features`` -> ``servo`` (control laws) -> ``kinematics`` / ``robots``
-> ``sim`` -> ``bench`` / ``cli``.
"""

__version__ = "0.1.0"
