"""Code that differs between the CPU and the other platforms, chosen when a function is lowered.

On CPU a while loop costs nothing beyond its body, so loops that skip work for lanes that need none pay off; a
GPU runs each while loop's iterations from the host (a device-to-host copy of its predicate each, unless the
loop runs in a command buffer), so the same loop inside the interpreter's loop costs more than the work it
skips. :func:`by_platform` is ``lax.platform_dependent`` with one addition: tests run either variant on any
platform (:func:`forced`), to check that both give the same results.

``platform_dependent`` traces both variants, and under ``vmap`` batches each of them (a cond's batching rule
traces its branches again): for the world step that is most of a runner's trace time. A function that knows
the platform it is traced for says so (:func:`lowering_for`), and only that variant is traced.
"""
from __future__ import annotations

import contextlib
import os

from jax import lax

_FORCED: list[str] = []
_TARGET: list[str] = []


def by_platform(*args, cpu, default):
    """``cpu(*args)`` when lowered for the CPU, else ``default(*args)`` (both must give the same results).
    Inside :func:`forced` that variant; inside :func:`lowering_for` the platform's, chosen while tracing."""
    chosen = _FORCED[-1] if _FORCED else _TARGET[-1] if _TARGET else None
    if chosen is None:
        return lax.platform_dependent(*args, cpu=cpu, default=default)
    return (cpu if chosen == "cpu" else default)(*args)


@contextlib.contextmanager
def _pushed(stack: list, value: str):
    stack.append(value)
    try:
        yield
    finally:
        stack.pop()


def lowering_for(platform: str):
    """Within the block, :func:`by_platform` traces only ``platform``'s variant (a device's ``platform``
    string: ``"cpu"``, ``"gpu"``, ...). For the body of a function jitted for one platform's devices; a
    :func:`forced` variant still wins."""
    return _pushed(_TARGET, str(platform))


def forced(variant: str):
    """Within the block, functions traced take ``variant`` (``"cpu"`` or ``"default"``) on every platform. Jitted
    functions traced before keep what they traced."""
    if variant not in ("cpu", "default"):
        raise ValueError(f"variant must be 'cpu' or 'default', not {variant!r}")
    return _pushed(_FORCED, variant)


#: XLA's default command-buffer commands on the GPU (``xla/debug_options_flags.cc``: fusions, cuBLAS / cuBLASLt,
#: custom calls, cuDNN, dynamic-slice fusions) and ``WHILE`` / ``CONDITIONAL``: a while loop whose condition and
#: body are commands runs inside the CUDA graph (a conditional node), with no device-to-host copy of its
#: predicate and no launch from the host per iteration. XLA drops the two where the driver lacks conditional
#: nodes (CUDA 12.3). Other platforms ignore the option.
DEVICE_LOOPS = "FUSION,CUBLAS,CUBLASLT,CUSTOM_CALL,CUDNN,DYNAMIC_SLICE_FUSION,WHILE,CONDITIONAL"


def gpu_loop_options() -> dict:
    """Compiler options for a jitted runner on the GPU: loops on the device (:data:`DEVICE_LOOPS`), or XLA's
    default (loops run from the host) with ``BTBATCH_GPU_LOOPS=host`` (to compare the two)."""
    mode = os.environ.get("BTBATCH_GPU_LOOPS", "device")
    if mode == "host":
        return {}
    if mode != "device":
        raise ValueError(f"BTBATCH_GPU_LOOPS must be 'device' or 'host', not {mode!r}")
    return {"xla_gpu_enable_command_buffer": DEVICE_LOOPS}
