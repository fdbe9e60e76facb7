"""``python -m visuomotor.cli``."""

from visuomotor.cli import main

raise SystemExit(main())
