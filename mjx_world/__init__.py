"""mjx_world: BEHAVIOR-1K activities as batched MJX symbolic worlds with OmniGibson-faithful primitives."""
