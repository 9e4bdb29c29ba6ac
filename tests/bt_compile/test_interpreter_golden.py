"""Golden traces of btcpp-semantics.md §8 (observed with behaviortreepy / BT.CPP 4.8.2) on the JAX interpreter.

Leaf types as in the spec's harness: ``A`` sync action, ``C`` condition, ``R`` stateful action; scripts
are per instance name. Expected rows are "root status | leaf calls in order" (halts are not calls).
G13 and the Precondition latch need the blackboard/script model and are not executable here.
All cases of one mode run in one vmapped call (bt_compile.trace.run_cases).
"""
import pytest

from bt_compile.trace import Case, run_cases

KINDS = {"A": "action", "C": "condition", "R": "stateful"}
RET3 = '<RetryUntilSuccessful num_attempts="3"><A name="a"/></RetryUntilSuccessful>'
R123 = '<R name="r1"/><R name="r2"/><R name="r3"/>'

# id: (mode, body, scripts, expected rows)
GOLDEN = {
    "G1": ("tick_once", f'<Sequence><C name="c"/>{RET3}</Sequence>', {"c": "S", "a": "FFS"},
           ["S|c a a a", "S|c a"]),
    "G2": ("exactly_once", f'<Sequence><C name="c"/>{RET3}</Sequence>', {"c": "S", "a": "FFS"},
           ["R|c a", "R|a", "S|a", "S|c a"]),
    "G3": ("tick_once", '<ReactiveSequence><C name="c"/><RetryUntilSuccessful num_attempts="5"><A name="a"/>'
           '</RetryUntilSuccessful></ReactiveSequence>', {"c": "SSF", "a": "F"}, ["F|c a c a c", "F|c"]),
    "G4": ("tick_once", '<RetryUntilSuccessful num_attempts="2"><R name="r"/></RetryUntilSuccessful>',
           {"r": "RFRF"}, ["R|r", "R|r r", "F|r"]),
    "G5": ("tick_once", '<ReactiveSequence><C name="c"/><R name="r"/></ReactiveSequence>',
           {"c": "SSFS", "r": "RRRRS"}, ["R|c r", "R|c r", "F|c", "R|c r", "R|c r"]),
    "G6a": ("tick_once", '<Sequence><A name="a"/><A name="b"/><A name="c"/></Sequence>',
            {"a": "S", "b": "FS", "c": "S"}, ["F|a b", "S|a b c", "S|a b c"]),
    "G6b": ("tick_once", '<SequenceWithMemory><A name="a"/><A name="b"/><A name="c"/></SequenceWithMemory>',
            {"a": "S", "b": "FS", "c": "S"}, ["F|a b", "S|b c", "S|a b c"]),
    "G6c": ("exactly_once", '<SequenceWithMemory><A name="a"/><A name="b"/><A name="c"/></SequenceWithMemory>',
            {"a": "S", "b": "FS", "c": "S"}, ["R|a", "F|b", "R|b", "S|c", "R|a"]),
    "G7": ("exactly_once", '<ReactiveSequence><C name="c"/><SequenceWithMemory><A name="a"/><R name="r"/>'
           '</SequenceWithMemory></ReactiveSequence>', {"c": "SSFS", "a": "S", "r": "RRS"},
           ["R|c a", "R|c r", "F|c", "R|c r", "S|c r"]),
    "G8a": ("tick_once", f"<Parallel>{R123}</Parallel>", {"r1": "RS", "r2": "RF", "r3": "R"},
            ["R|r1 r2 r3", "F|r1 r2", "F|r1 r2"]),
    "G8b": ("tick_once", f'<Parallel success_count="1">{R123}</Parallel>', {"r1": "RR", "r2": "RS", "r3": "R"},
            ["R|r1 r2 r3", "S|r1 r2"]),
    "G8c": ("tick_once", f'<Parallel success_count="-2">{R123}</Parallel>', {"r1": "S", "r2": "RS", "r3": "R"},
            ["R|r1 r2 r3", "S|r2"]),
    "G8d": ("tick_once", f'<Parallel success_count="3" failure_count="3">{R123}</Parallel>',
            {"r1": "RF", "r2": "R", "r3": "R"}, ["R|r1 r2 r3", "F|r1"]),
    "G8e": ("tick_once", '<ParallelAll max_failures="1"><R name="r1"/><R name="r2"/></ParallelAll>',
            {"r1": "F", "r2": "RRS"}, ["R|r1 r2", "R|r2", "F|r2"]),
    "G9": ("tick_once", '<ReactiveFallback><C name="c"/><R name="r"/></ReactiveFallback>',
           {"c": "FFSF", "r": "R"}, ["R|c r", "R|c r", "S|c", "R|c r"]),
    "G10": ("tick_once", '<WhileDoElse><C name="c"/><R name="d"/><R name="e"/></WhileDoElse>',
            {"c": "SFS", "d": "R", "e": "R"}, ["R|c d", "R|c e", "R|c d"]),
    "G11": ("exactly_once", '<Sequence><Repeat num_cycles="3"><A name="a"/></Repeat><KeepRunningUntilFailure>'
            '<A name="k"/></KeepRunningUntilFailure></Sequence>', {"a": "S", "k": "SF"},
            ["R|a", "R|a", "R|a k", "F|k", "R|a"]),
    "G12": ("tick_once", '<IfThenElse><C name="c"/><R name="t"/><R name="e"/></IfThenElse>',
            {"c": "SF", "t": "RS", "e": "F"}, ["R|c t", "S|t", "F|c e"]),
    # tick-clock model, tick_ms = 40: K(100) = 3
    "G14": ("tick_once", '<Timeout msec="100"><R name="r"/></Timeout>', {"r": "R"},
            ["R|r", "R|r", "R|r", "F|", "R|r r"]),
    "G15": ("exactly_once", '<Delay delay_msec="100"><R name="r"/></Delay>', {"r": "RS"},
            ["R|", "R|", "R|", "R|r", "S|r"]),
    # Sleep / Timeout per sleep_node.cpp and timeout_node.h under the tick-clock model (§6): Sleep is R for
    # K ticks, then S on the tick after expiry; msec=0 is S at once; a child finishing first passes through
    "Gs-sleep": ("exactly_once", '<Sequence><Sleep msec="100"/><A name="a"/></Sequence>', {"a": "S"},
                 ["R|", "R|", "R|", "S|a", "R|"]),
    "Gs-sleep-zero": ("exactly_once", '<Sequence><Sleep msec="0"/><A name="a"/></Sequence>', {"a": "F"},
                      ["F|a", "F|a"]),
    "Gs-timeout-child-first": ("exactly_once", '<Timeout msec="200"><R name="r"/></Timeout>', {"r": "RRS"},
                               ["R|r", "R|r", "S|r", "S|r"]),  # restarted: the script's last S repeats
    "Gs-delay-zero": ("exactly_once", '<Delay delay_msec="0"><A name="a"/></Delay>', {"a": "S"},
                      ["R|", "S|a", "R|"]),
    "Gx-nested-retry-exactly": ("exactly_once", '<RetryUntilSuccessful num_attempts="2"><RetryUntilSuccessful '
                                'num_attempts="2"><A name="a"/></RetryUntilSuccessful></RetryUntilSuccessful>',
                                {"a": "F"}, ["R|a", "R|a a", "F|a"]),
    "Gx-nested-retry-once": ("tick_once", '<RetryUntilSuccessful num_attempts="2"><RetryUntilSuccessful '
                             'num_attempts="2"><A name="a"/></RetryUntilSuccessful></RetryUntilSuccessful>',
                             {"a": "F"}, ["F|a a a a"]),
    "Gx-while-stateful-cond": ("tick_once", '<WhileDoElse><R name="c"/><R name="d"/></WhileDoElse>',
                               {"c": "SF", "d": "RRS"}, ["R|c d", "R|d", "S|d", "F|c"]),
    "Gx-run-once": ("tick_once", '<Sequence><RunOnce><A name="a"/></RunOnce><A name="b"/></Sequence>',
                    {"a": "F", "b": "S"}, ["F|a", "S|b", "S|b"]),
}


def _xml(body):
    return f'<root BTCPP_format="4"><BehaviorTree ID="Main">{body}</BehaviorTree></root>'


def _rows(trace):
    return [f"{r['status'][0]}|{' '.join(r['ticked'])}" for r in trace]


@pytest.fixture(scope="module")
def observed():
    out = {}
    for mode in ("exactly_once", "tick_once"):
        names = [k for k, v in GOLDEN.items() if v[0] == mode]
        cases = [Case(id=k, xml=_xml(GOLDEN[k][1]), script=GOLDEN[k][2], max_ticks=len(GOLDEN[k][3]),
                      leaf_kinds=KINDS) for k in names]
        res = run_cases(cases, mode=mode, tick_ms=40, by="name", stop_at_done=False)
        out.update({r["id"]: r for r in res})
    return out


#: cases BT.CPP runs deterministically (no timers): checked against behaviortreepy too, which shows the
#: spec's observations and the harness agree
UNTIMED = [k for k, v in GOLDEN.items() if not any(t in v[1] for t in ("Timeout", "Delay", "Sleep"))]


@pytest.mark.parametrize("gid", UNTIMED)
def test_golden_on_behaviortreepy(gid):
    from btcpp_harness import Harness

    mode, body, script, expected = GOLDEN[gid]
    rows = Harness(KINDS).run(_xml(body), script, len(expected), mode=mode)
    assert [f"{s[0]}|{' '.join(calls)}" for s, calls in rows] == expected


@pytest.mark.parametrize("gid", list(GOLDEN))
def test_golden(gid, observed):
    expected = GOLDEN[gid][3]
    got = observed[gid]
    assert "error" not in got, got
    assert _rows(got["trace"]) == expected
