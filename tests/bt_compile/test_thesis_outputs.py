"""The front end on all 216 recorded model outputs of the thesis; reference: OmniGibson's recorded verdicts
(verdicts-calibration.jsonl: ``ticks == 0`` <=> the thesis executor could not parse the tree)."""
import json
import re

import pytest

from bt_compile.diagnostics import CODES
from bt_compile.extract import extract
from bt_compile.pipeline import compile_output
from tests.conftest import EPISODES

#: A ticks-0 verdict whose hand-written reason says the SIMULATOR failed, not the parser. The omnigibson
#: doc counts 2 such records among all 216 episodes; neither is in the released calibration file (the
#: test below asserts that this exclusion removes nothing there, so a future file with them still passes
#: and one without them keeps the comparison exact).
SIMULATOR_FAILURE = re.compile(r"simulator|isaac|segfault|crash|exception|physx", re.IGNORECASE)
PARSE_WORDS = re.compile(r"pars|xml|malformed|wrapper|schema|invalid bt|structure", re.IGNORECASE)


def _load(name):
    path = EPISODES / name
    if not path.exists():
        pytest.skip("../shared not available")
    return [json.loads(line) for line in path.read_text().splitlines()]


@pytest.fixture(scope="module")
def records():
    return _load("outputs.jsonl")


@pytest.fixture(scope="module")
def verdicts():
    return {v["id"]: v for v in _load("verdicts-calibration.jsonl")}


def text_of(r):
    return r["output"] if r["output"] is not None else r["bt_xml"]


@pytest.mark.parametrize("dialect", ["btcpp", "thesis_executor"])
@pytest.mark.parametrize("lexical", ["exact", "lenient"])
@pytest.mark.parametrize("extraction", ["thesis", "lenient"])
def test_every_record_goes_through_without_exception(records, dialect, lexical, extraction):
    assert len(records) == 216
    for r in records:
        c = compile_output(text_of(r), dialect=dialect, lexical=lexical, extraction=extraction,
                           compile_program=False)
        assert all(d.code in CODES and d.code != "internal_error" for d in c.diagnostics), r["id"]
        assert (c.failure_class is None) == (c.validation is not None and c.validation.runnable)


def _unrunnable(records, *, use_bt_xml=False):
    out = set()
    for r in records:
        if use_bt_xml:
            c = compile_output(r["bt_xml"], dialect="thesis_executor", extraction="none", compile_program=False)
        else:
            c = compile_output(text_of(r), dialect="thesis_executor", compile_program=False)
        if c.failure_class is not None:
            out.add(r["id"])
    return out


@pytest.mark.parametrize("use_bt_xml", [False, True], ids=["from_output", "from_executed_xml"])
def test_unrunnable_set_equals_recorded_ticks_zero(records, verdicts, use_bt_xml):
    excluded = {i for i, v in verdicts.items() if v["ticks"] == 0 and v["reason"]
                and SIMULATOR_FAILURE.search(v["reason"]) and not PARSE_WORDS.search(v["reason"])}
    assert excluded == set()  # see SIMULATOR_FAILURE: none of the 2 is in the released calibration file
    ticks0 = {i for i, v in verdicts.items() if v["ticks"] == 0} - excluded
    ours = _unrunnable(records, use_bt_xml=use_bt_xml) & set(verdicts)
    assert len(ticks0) == 31
    missing, extra = sorted(ticks0 - ours), sorted(ours - ticks0)
    assert not missing and not extra, (missing, extra)


def test_sixty_parse_failures_overall(records):
    """omnigibson-primitives.md §d: 60 recorded trees fail the thesis executor's parser."""
    assert len(_unrunnable(records)) == 60
    assert _unrunnable(records) == _unrunnable(records, use_bt_xml=True)


def test_hallucinated_actions_compile_and_fail_at_tick(records):
    """SET_ON, STACK_ON_TOP, RETURN_TO, GO_TO, TOGOVERNER: parse fine in the executor, unknown leaves."""
    unknown = set()
    for r in records:
        c = compile_output(text_of(r), dialect="thesis_executor", compile_program=False)
        if c.failure_class is None:
            unknown |= {n.id for n in c.expanded.walk() if n.tag == "Action" and
                        any(d.code == "unknown_leaf" and d.line == n.line for d in c.diagnostics)}
    assert unknown <= {"SET_ON", "STACK_ON_TOP", "RETURN_TO", "GO_TO", "TOGOVERNER", "Action"}
    assert {"SET_ON", "STACK_ON_TOP", "RETURN_TO"} <= unknown


def test_extraction_reproduces_executed_xml(records):
    assert sum(1 for r in records if r["output"] is not None and extract(r["output"]).xml == r["bt_xml"]) >= 203


def _compile_runnable(records, every):
    program = pytest.importorskip("bt_compile.program")
    n = 0
    for k, r in enumerate(records):
        c = compile_output(text_of(r), dialect="thesis_executor", compile_program=(k % every == 0))
        if c.validation is not None and c.validation.runnable:
            n += 1
            if k % every == 0:
                assert c.program is not None, (r["id"], [str(d) for d in c.diagnostics if d.severity == "error"])
                assert c.program.size in program.BUCKETS and int(c.program.n_nodes) == len(
                    list(c.expanded.walk()))
    assert n == 216 - 60


def test_runnable_records_compile_to_programs(records):
    _compile_runnable(records, every=6)


@pytest.mark.slow
def test_all_runnable_records_compile_to_programs(records):
    _compile_runnable(records, every=1)
