"""``python -m bench.planner`` (:func:`bench.planner.cli.main`)."""
import sys

from .cli import main

sys.exit(main())
