"""``python -m game``: the same entry point as the ``splashbox`` console script."""

from game.cli import main

raise SystemExit(main())
