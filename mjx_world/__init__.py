"""mjx_world: BEHAVIOR-1K activities as batched MJX symbolic worlds with OmniGibson-faithful primitives."""
import os

# BLAS thread pools (scipy's OpenBLAS, loaded with the planner's and the outcome fit's scipy) compete with XLA's
# CPU threads for the same cores: on 2 cores their mere presence cost the hot loop a third of its episodes/s
# (docs/performance.md). Set before numpy/scipy load them; a value the user set is kept.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
