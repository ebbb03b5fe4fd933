"""``python -m rotrack``: the same as the ``rotrack`` command."""

from rotrack.analysis.cli import main

if __name__ == "__main__":  # not when a worker process imports this module as its __main__
    raise SystemExit(main())
