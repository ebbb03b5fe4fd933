"""``python -m rotrack``: the same as the ``rotrack`` command."""

from rotrack.analysis.cli import main

raise SystemExit(main())
