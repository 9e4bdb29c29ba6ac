"""``python -m vlm.dataset``."""
import sys

from .build import main

sys.exit(main())
