"""bench: sweeps, metrics and reports over compiled trees and randomized worlds."""
import os

# one BLAS thread, as mjx_world/__init__.py explains; here too because `python -m bench.X` loads numpy (through
# jax) before it imports mjx_world
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
