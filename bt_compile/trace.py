"""``python -m bt_compile.trace``: run the compiled JAX program with scripted leaves and print its trace.

Contract (docs/cli.md):

    python -m bt_compile.trace TREE.xml --script SCRIPT.json [--max-ticks N]
    python -m bt_compile.trace --batch CASES.jsonl          # lines {"id", "xml", "script", "max_ticks"}

Output: one JSON line per case, ``{"id", "trace": [{"tick": i, "status": ..., "ticked": [leaf IDs]}]}``,
one row per root micro-tick (``tickExactlyOnce``), stopping after the first non-RUNNING root status or
``max_ticks``. Leaves behave as BT.CPP stateful actions. A case that cannot be compiled gets
``"trace": []`` and an ``"error": {"class", "message"}`` member. All cases of a batch run in ONE vmapped
call per bucket of the jitted interpreter.

Extensions: ``--mode tick_once`` (rows per ``tickOnce``), ``--tick-ms`` (timer model),
``--leaf-kinds`` JSON mapping leaf ID -> ``stateful`` | ``action`` | ``condition``.
"""
from __future__ import annotations

import json
import os
import sys
from dataclasses import dataclass, field
from typing import Iterable, Mapping

import jax
import numpy as np

from bt_compile import ast, cli, interpreter, program, scripted, status
from bt_compile.cli import CliError, load_json, read_text
from bt_compile.nodes import Kind
from bt_compile.parse import parse

DEFAULT_MAX_TICKS = 100
#: Cases per vmapped call (the last chunk is padded), so every batch has one shape per bucket.
CHUNK = 256
LEAF_KINDS = {"stateful": Kind.STATEFUL_ACTION, "action": Kind.ACTION, "sync": Kind.ACTION,
              "condition": Kind.CONDITION}


class CaseError(ValueError):
    """A case that cannot run: ``code`` is a failure class (``malformed_xml``, ``unsupported_node``...)."""

    def __init__(self, code: str, message: str):
        super().__init__(message)
        self.code = code


def _xml_to_ast(xml: str) -> ast.Node:
    """The main tree's root node of a BT.CPP XML document (SubTrees are not expanded here)."""
    res = parse(xml)
    if res.doc is None:
        d = res.diagnostics[0] if res.diagnostics else None
        raise CaseError(getattr(d, "code", "malformed_xml"), getattr(d, "message", "unparsable XML"))
    doc = res.doc
    if doc.main_tree_to_execute:
        tree = doc.tree(doc.main_tree_to_execute)
        if tree is None:
            raise CaseError("not_btcpp", f"Can't find a tree with name: {doc.main_tree_to_execute}")
    elif len({t.id for t in doc.trees}) == 1:
        tree = doc.trees[-1]
    else:
        raise CaseError("not_btcpp", "[main_tree_to_execute] was not specified correctly")
    if tree.root is None:
        raise CaseError("not_btcpp", f"BehaviorTree {tree.id} must have exactly one child")
    return tree.root


@dataclass
class Case:
    """One trace request."""

    id: object
    xml: str
    script: Mapping[str, object]
    max_ticks: int = DEFAULT_MAX_TICKS
    leaf_kinds: Mapping[str, str] = field(default_factory=dict)


def _symbols():
    table: dict[str, int] = {}

    def resolve(kinds: Mapping[str, str]):
        def resolve_leaf(node: ast.Node):
            kind = LEAF_KINDS.get(str(kinds.get(node.id, "stateful")).lower())
            if kind is None:
                raise CaseError("bad_parameters", f"unknown leaf kind {kinds.get(node.id)!r} for {node.id}")
            return kind, table.setdefault(node.id, len(table))
        return resolve_leaf

    return resolve


def _pow2_at_least(n: int, lo: int = 8) -> int:
    out = lo
    while out < n:
        out *= 2
    return out


def run_cases(cases: Iterable[Case], *, mode: str = "exactly_once", tick_ms: int | None = None,
              by: str = "id", stop_at_done: bool = True) -> list[dict]:
    """Traces of many cases: one vmapped interpreter call per bucket. Output dicts in input order.

    ``by="name"`` keys scripts (and reports ``ticked``) by instance name instead of leaf ID;
    ``stop_at_done=False`` keeps ticking after a root completion (rows until ``max_ticks`` or ERROR).
    """
    tick_ms = interpreter.DEFAULT_TICK_MS if tick_ms is None else tick_ms
    cases = list(cases)
    out: list[dict | None] = [None] * len(cases)
    groups: dict[int, list] = {}
    resolve = _symbols()
    for i, case in enumerate(cases):
        try:
            root = _xml_to_ast(case.xml)
            prog, info = program.compile_with_info(root, resolve_leaf=resolve(case.leaf_kinds), host=True)
            state = scripted.make_state(info, dict(case.script or {}), by=by, host=True)
        except (CaseError, program.CompileError) as exc:
            out[i] = {"id": case.id, "trace": [], "error": {"class": exc.code, "message": str(exc)}}
            continue
        except ValueError as exc:  # bad script statuses
            out[i] = {"id": case.id, "trace": [], "error": {"class": "bad_script", "message": str(exc)}}
            continue
        groups.setdefault(info.bucket, []).append((i, prog, info, state))
    wake = interpreter.mode_wake(mode)
    for bucket, group in sorted(groups.items()):
        T = _pow2_at_least(max(int(cases[i].max_ticks) for i, *_ in group))
        fn = interpreter.runner(scripted.leaf_fn, trace_ticks=T, record_trace=True, tick_ms=tick_ms, batch="p")
        for lo in range(0, len(group), CHUNK):
            items = group[lo:lo + CHUNK]
            pad = items + [items[0]] * (CHUNK - len(items))  # one batch shape: no recompilation
            progs = program.stack([p for _, p, _, _ in pad])
            states = scripted.stack([s for *_, s in pad])
            keys = jax.random.split(jax.random.key(0), CHUNK)
            horizon = max(int(cases[i].max_ticks) for i, *_ in items)
            res = jax.device_get(fn(progs, states, keys, horizon, wake, not stop_at_done))
            _collect(out, cases, items, res, by, stop_at_done)
    return out  # type: ignore[return-value]


def _collect(out, cases, items, res, by, stop_at_done):
    ts, tt, tc = (np.asarray(x) for x in (res.trace_status, res.trace_ticked, res.trace_count))
    L = tt.shape[-1]
    for b, (i, _, info, _) in enumerate(items):
        labels = info.ids if by == "id" else info.names
        rows = []
        for t in range(int(cases[i].max_ticks)):
            s = int(ts[b, t])
            if s < 0:
                break
            if tc[b, t] > L:
                raise RuntimeError(f"case {cases[i].id}: more than {L} leaf calls in tick {t}")
            rows.append({"tick": t, "status": status.name(s), "ticked": [labels[int(n)] for n in tt[b, t, :tc[b, t]]]})
            if s == status.ERROR or (stop_at_done and s != status.RUNNING):
                break
        out[i] = {"id": cases[i].id, "trace": rows}
        if int(res.error[b]):
            out[i]["error"] = {"class": "leaf_contract", "message": interpreter.ERROR_NAMES[int(res.error[b])]}


def _read_cases(path: str) -> list[Case]:
    """The cases of a ``--batch`` file; :class:`bt_compile.cli.CliError` for an unreadable file or a line
    that is not a case object (``{"xml": ...}``)."""
    cases = []
    for n, line in enumerate(read_text(path, "batch file").splitlines()):
        if not line.strip():
            continue
        d = load_json(line, f"{path} line {n + 1}")
        if not isinstance(d, dict) or not isinstance(d.get("xml"), str):
            raise CliError(f"{path} line {n + 1}: a case is a JSON object with an \"xml\" string")
        cases.append(Case(id=d.get("id", n), xml=d["xml"], script=d.get("script") or {},
                          max_ticks=int(d.get("max_ticks") or DEFAULT_MAX_TICKS),
                          leaf_kinds=d.get("leaf_kinds") or {}))
    return cases


def main(argv: list[str] | None = None) -> int:
    """The CLI. Usage errors (a missing or unreadable file, JSON that is not JSON, a single TREE.xml that
    does not compile) print one ``error:`` line and exit 2; a --batch case that does not compile stays data
    (its row carries ``"error"``)."""
    ap = cli.parser("python -m bt_compile.trace", __doc__.split("\n\n")[0])
    ap.add_argument("tree", nargs="?", help="TREE.xml (BT.CPP v4 XML); or --batch")
    ap.add_argument("--script", help="SCRIPT.json: leaf ID -> list of statuses (leaves not named succeed)")
    ap.add_argument("--max-ticks", type=cli.positive_int, default=DEFAULT_MAX_TICKS, help="root ticks at most")
    ap.add_argument("--batch", help="CASES.jsonl, lines {id, xml, script, max_ticks} (instead of TREE.xml)")
    ap.add_argument("--mode", choices=("exactly_once", "tick_once"), default="exactly_once",
                    help="one trace row per tickExactlyOnce or per tickOnce")
    ap.add_argument("--tick-ms", type=int, default=None, help="timer model: ms per tick (default: the interpreter's)")
    ap.add_argument("--leaf-kinds", help="JSON: leaf ID -> stateful|action|condition (default: all stateful)")
    args = ap.parse_args(argv)
    if bool(args.tree) == bool(args.batch):
        ap.error("give either TREE.xml (with --script) or --batch CASES.jsonl")
    try:
        kinds = cli.load_json(args.leaf_kinds, "--leaf-kinds") if args.leaf_kinds else {}
        if args.batch:
            cases = _read_cases(args.batch)
            for c in cases:
                c.leaf_kinds = {**kinds, **c.leaf_kinds}
        else:
            xml = read_text(args.tree, "tree")
            script = cli.load_json(read_text(args.script, "script"), args.script) if args.script else {}
            if not isinstance(script, dict):
                raise cli.CliError(f"script {args.script!r} must be a JSON object (leaf ID -> statuses)")
            cases = [Case(id=os.path.basename(args.tree), xml=xml, script=script, max_ticks=args.max_ticks,
                          leaf_kinds=kinds)]
    except cli.CliError as e:
        return cli.fail(str(e))
    cli.persistent_cache(0.0)    # every bucket: repeated CLI calls of the same one skip its compile
    rows = run_cases(cases, mode=args.mode, tick_ms=args.tick_ms)
    for row in rows:
        sys.stdout.write(json.dumps(row) + "\n")
    if args.tree and "error" in rows[0] and not rows[0]["trace"]:
        e = rows[0]["error"]
        return cli.fail(f"{args.tree}: {e['class']}: {e['message']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
