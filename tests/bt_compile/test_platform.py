"""bt_compile.platform: which variant ``by_platform`` traces, and that the runner traces only its platform's."""
from __future__ import annotations

import jax
import jax.numpy as jnp

from bt_compile import platform


def _variants(x):
    return platform.by_platform(x, cpu=lambda v: v + 1, default=lambda v: v + 2)


def _trace(x):
    """A jaxpr of ``_variants`` traced now (a new function each time: make_jaxpr caches traces per function,
    as jit does, so a traced function keeps the variants it was traced with)."""
    return jax.make_jaxpr(lambda v: _variants(v))(x)


def _has_platform_index(jaxpr) -> bool:
    return "platform_index" in str(jaxpr)


def test_by_platform_resolves_at_lowering_without_a_target():
    jx = _trace(jnp.int32(0))
    assert _has_platform_index(jx)                       # both variants traced, one picked when lowered
    assert int(jax.jit(_variants)(jnp.int32(0))) == (1 if jax.default_backend() == "cpu" else 2)


def test_lowering_for_traces_one_variant():
    for plat, want in (("cpu", 1), ("gpu", 2), ("tpu", 2)):
        with platform.lowering_for(plat):
            jx = _trace(jnp.int32(0))
        assert not _has_platform_index(jx)
        assert int(jax.core.eval_jaxpr(jx.jaxpr, jx.consts, jnp.int32(0))[0]) == want
    assert platform._TARGET == []                        # the context is left as it was


def test_forced_wins_over_the_target():
    with platform.lowering_for("cpu"), platform.forced("default"):
        jx = _trace(jnp.int32(0))
    assert int(jax.core.eval_jaxpr(jx.jaxpr, jx.consts, jnp.int32(0))[0]) == 2


def test_runner_traces_only_its_platforms_variants():
    """The evaluator's chunk runner, jitted for this machine's devices, holds no platform switch (the world
    step's ``_materialize`` and the flow interpreter's key derivation are traced for this platform only)."""
    from bt_compile import program as program_mod
    from mjx_world import evaluate as V
    from mjx_world.episodes import compile_sample
    from mjx_world.generator import sample_instances
    from mjx_world.task import load_task

    task = load_task("carrying_in_groceries")
    xml = ('<root BTCPP_format="4"><BehaviorTree ID="MainTree"><Sequence><Action ID="NAVIGATE_TO" obj="bag"/>'
           '<Action ID="GRASP" obj="bag"/><Action ID="PLACE_ON_TOP" obj="car"/></Sequence></BehaviorTree></root>')
    batch = program_mod.stack([compile_sample(xml, task, is_xml=True).compiled.program])
    inst = sample_instances(task, jax.random.PRNGKey(0), 4)
    for path in ("flow", "general"):
        fn, args, _ = V.chunk_call(batch, task, inst, jax.random.PRNGKey(1), rows=4, path=path)
        text = fn.trace(*args).jaxpr
        assert not _has_platform_index(text), path
