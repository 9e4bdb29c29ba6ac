"""The command lines say no: a bad flag value, an unknown task, an input that cannot be read is ONE
``error`` line on stderr and a non-zero exit (issue #16), never a traceback or an empty success. Every
case runs the CLI's ``main`` in this process and stops before any simulation."""
import json

import pytest

from bench import replay, sweep
from bench import task_select
from bt_compile import cli, trace


def _err(capsys, fn, argv):
    """(exit code, stderr) of ``fn(argv)``, argparse's SystemExit included."""
    capsys.readouterr()
    try:
        rc = fn(argv)
    except SystemExit as e:
        rc = e.code
    err = capsys.readouterr().err.strip()
    return rc, err


def _one_line(err: str, *needles: str):
    assert err and "\n" not in err and "Traceback" not in err, err
    assert "error" in err
    for n in needles:
        assert n in err, (n, err)


def _sweep(capsys, tmp_path, *extra):
    return _err(capsys, sweep.main, ["--model", "replay", "--out", str(tmp_path / "out"), "--no-progress",
                                     "--no-report", *extra])


@pytest.mark.parametrize("k", ["0", "-2", "three"])
def test_sweep_rejects_a_k_below_one(capsys, tmp_path, k):
    rc, err = _sweep(capsys, tmp_path, "--k", k)
    assert rc == 2
    _one_line(err, "--k")
    assert not (tmp_path / "out").exists()


def test_sweep_unknown_task_is_refused_with_did_you_mean(capsys, tmp_path):
    rc, err = _sweep(capsys, tmp_path, "--tasks", "turning_on_radoi")
    assert rc == 2
    _one_line(err, "unknown task 'turning_on_radoi'", "did you mean", "turning_on_radio")


def test_sweep_unknown_task_without_a_close_name(capsys, tmp_path):
    rc, err = _sweep(capsys, tmp_path, "--tasks", "00_turning_on_radio,zzqqxx")
    assert rc == 2
    _one_line(err, "'zzqqxx'")


def test_sweep_empty_task_list(capsys, tmp_path):
    rc, err = _sweep(capsys, tmp_path, "--tasks", " , ")
    assert rc == 2
    _one_line(err, "names no task")


def test_sweep_task_file_missing_or_a_directory(capsys, tmp_path):
    rc, err = _sweep(capsys, tmp_path, "--tasks", str(tmp_path / "tasks.txt"))
    assert rc == 2
    _one_line(err, "does not exist")
    rc, err = _sweep(capsys, tmp_path, "--tasks", str(tmp_path))
    assert rc == 2
    _one_line(err, "is a directory")


def test_sweep_task_file_with_an_unknown_task(capsys, tmp_path):
    f = tmp_path / "tasks.txt"
    f.write_text("00_turning_on_radio\nputting_away_halloween_decorations  # wrong case\n")
    rc, err = _sweep(capsys, tmp_path, "--tasks", str(f))
    assert rc == 2
    _one_line(err, "putting_away_halloween_decorations", "putting_away_Halloween_decorations")


def test_sweep_corpus_missing(capsys, tmp_path):
    rc, err = _sweep(capsys, tmp_path, "--corpus", str(tmp_path / "mine.jsonl"))
    assert rc == 2
    _one_line(err, "--corpus", "does not exist")


def test_sweep_out_is_a_file(capsys, tmp_path):
    (tmp_path / "out").write_text("x")
    rc, err = _sweep(capsys, tmp_path)
    assert rc == 2
    _one_line(err, "--out", "is a file")


@pytest.mark.parametrize("flag,value", [("--instances", "0"), ("--noise", "1.5"), ("--max-ticks", "0")])
def test_sweep_rejects_out_of_range_numbers(capsys, tmp_path, flag, value):
    rc, err = _sweep(capsys, tmp_path, flag, value)
    assert rc == 2
    _one_line(err, flag)


@pytest.mark.parametrize("build", [sweep.build_parser, lambda: _parser_of(replay.main), lambda: _parser_of(trace.main)])
def test_every_flag_has_help_and_shows_its_default(build):
    ap = build()
    for a in ap._actions:
        if a.dest == "help":
            continue
        assert a.help, f"{a.option_strings or a.dest} has no help"
        text = ap.formatter_class("x")._get_help_string(a)
        if a.default not in (None, False) and a.default is not __import__("argparse").SUPPRESS:
            assert "default" in text, f"{a.option_strings}: {text!r} does not show its default"


def _parser_of(main):
    """The parser a CLI's ``main`` builds (captured from cli.parser)."""
    made = []
    orig = cli.parser

    def capture(*a, **kw):
        made.append(orig(*a, **kw))
        return made[-1]

    import unittest.mock as um
    with um.patch.object(cli, "parser", capture):
        try:
            main(["--help"])
        except SystemExit:
            pass
    return made[0]


def test_replay_missing_input(capsys, tmp_path):
    rc, err = _err(capsys, replay.main, [str(tmp_path / "none.jsonl"), "--out", str(tmp_path / "o.jsonl")])
    assert rc == 2
    _one_line(err, "none.jsonl", "does not exist")
    assert not (tmp_path / "o.jsonl").exists()


def test_replay_input_is_a_directory(capsys, tmp_path):
    rc, err = _err(capsys, replay.main, [str(tmp_path), "--out", str(tmp_path / "o.jsonl")])
    assert rc == 2
    _one_line(err, "is a directory")


def test_replay_unwritable_output(capsys, tmp_path):
    src = tmp_path / "in.jsonl"
    src.write_text("")
    rc, err = _err(capsys, replay.main, [str(src), "--out", str(tmp_path / "no" / "o.jsonl")])
    assert rc == 2
    _one_line(err, "--out")


def test_replay_instances_below_one(capsys, tmp_path):
    src = tmp_path / "in.jsonl"
    src.write_text("")
    rc, err = _err(capsys, replay.main, [str(src), "--out", str(tmp_path / "o.jsonl"), "--instances", "0"])
    assert rc == 2
    _one_line(err, "--instances")


def test_trace_missing_tree(capsys, tmp_path):
    rc, err = _err(capsys, trace.main, [str(tmp_path / "tree.xml")])
    assert rc == 2
    _one_line(err, "tree.xml", "does not exist")


def test_trace_non_xml_tree_exits_non_zero(capsys, tmp_path):
    f = tmp_path / "notes.txt"
    f.write_text("this is not XML\n")
    capsys.readouterr()
    rc = trace.main([str(f)])
    out, err = capsys.readouterr()
    assert rc == 2
    _one_line(err.strip(), "notes.txt", "malformed_xml")
    row = json.loads(out)          # the contract's row is still written
    assert row["trace"] == [] and row["error"]["class"] == "malformed_xml"


def test_trace_unreadable_script_and_bad_json(capsys, tmp_path):
    tree = tmp_path / "t.xml"
    tree.write_text('<root BTCPP_format="4"><BehaviorTree ID="M"><A/></BehaviorTree></root>')
    rc, err = _err(capsys, trace.main, [str(tree), "--script", str(tmp_path / "s.json")])
    assert rc == 2
    _one_line(err, "s.json", "does not exist")
    (tmp_path / "s.json").write_text("{not json")
    rc, err = _err(capsys, trace.main, [str(tree), "--script", str(tmp_path / "s.json")])
    assert rc == 2
    _one_line(err, "not JSON")
    rc, err = _err(capsys, trace.main, [str(tree), "--leaf-kinds", "[1,"])
    assert rc == 2
    _one_line(err, "--leaf-kinds")


def test_trace_batch_missing_or_not_jsonl(capsys, tmp_path):
    rc, err = _err(capsys, trace.main, ["--batch", str(tmp_path / "cases.jsonl")])
    assert rc == 2
    _one_line(err, "does not exist")
    (tmp_path / "cases.jsonl").write_text('{"id": 1}\n')
    rc, err = _err(capsys, trace.main, ["--batch", str(tmp_path / "cases.jsonl")])
    assert rc == 2
    _one_line(err, "line 1", "xml")


def test_read_text_not_utf8(tmp_path):
    f = tmp_path / "b.bin"
    f.write_bytes(b"\xff\xfe\x00bad")
    with pytest.raises(cli.CliError, match="not UTF-8"):
        cli.read_text(str(f), "file")
    assert "\ufffd" in cli.read_text(str(f), "file", errors="replace")


def test_sweep_lexical_flag_choices_and_effect(capsys, tmp_path):
    rc, err = _sweep(capsys, tmp_path, "--lexical", "loose")
    assert rc == 2
    _one_line(err, "--lexical")
    assert sweep.build_parser().parse_args(["--model", "replay", "--out", "x"]).lexical == "strict"
    from mjx_world import episodes
    from mjx_world.task import load_task
    task = load_task("turning_on_radio")
    xml = ('<root main_tree_to_execute="M"><BehaviorTree ID="M"><Sequence>'
           '<Action ID="Toggle_On" obj="radio"/></Sequence></BehaviorTree></root>')
    strict = episodes.compile_sample(xml, task, is_xml=True, lexical=task_select.LEXICAL["strict"])
    lenient = episodes.compile_sample(xml, task, is_xml=True, lexical=task_select.LEXICAL["lenient"])
    # strict: the thesis executor's behaviour, the name stays unknown (it fails when ticked); lenient rewrites it
    assert strict.compiled.info.ids[-1] == "Toggle_On" and lenient.compiled.info.ids[-1] == "TOGGLE_ON"


@pytest.mark.parametrize("value,on", [("off", False), ("0", False), ("OFF", False), ("{tmp}/c", True)])
def test_one_persistent_cache_switch_for_every_cli(monkeypatch, tmp_path, value, on):
    """bench.sweep and bt_compile.trace both take the cache from cli.persistent_cache: one variable, one default,
    ``off`` and ``0`` both turn it off (jax.config.update is recorded, not applied)."""
    import jax
    updates = []
    monkeypatch.setattr(jax.config, "update", lambda k, v: updates.append((k, v)))
    monkeypatch.setenv("BTBATCH_JAX_CACHE", value.format(tmp=tmp_path))
    got = cli.persistent_cache(0.5)
    assert (got is not None) is on
    assert updates == ([("jax_compilation_cache_dir", f"{tmp_path}/c"),
                        ("jax_persistent_cache_min_compile_time_secs", 0.5)] if on else [])
    monkeypatch.delenv("BTBATCH_JAX_CACHE")
    updates.clear()
    assert cli.persistent_cache(0.0).endswith("/.cache/btbatch/jax")
    assert not hasattr(sweep, "_persistent_cache") and not hasattr(trace, "_enable_compile_cache")
