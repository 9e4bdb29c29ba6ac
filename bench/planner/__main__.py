"""``python -m bench.planner`` (:func:`bench.planner.cli.main`)."""
import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
