"""``python -m bench.report DIR``."""
from .cli import main

raise SystemExit(main())
