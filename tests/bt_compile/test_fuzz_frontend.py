"""Property tests: extract / parse / validate / compile_output never raise, on random and mutated text.

The default suite runs 4 x 100 examples; ``-m slow`` runs 10x more."""
import json

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bt_compile.diagnostics import CODES, Diagnostic
from bt_compile.extract import extract
from bt_compile.parse import parse
from bt_compile.pipeline import compile_output
from bt_compile.validate import validate
from tests.conftest import EPISODES


def _corpus():
    path = EPISODES / "outputs.jsonl"
    if not path.exists():
        return ['<root main_tree_to_execute="MainTree"><BehaviorTree ID="MainTree"><Sequence>'
                '<Action ID="GRASP" obj="a"/><SubTree ID="S" x="{y}"/></Sequence></BehaviorTree>'
                '<BehaviorTree ID="S"><PLACE_ON_TOP obj="{x}"/></BehaviorTree></root>']
    rs = [json.loads(line) for line in path.read_text().splitlines()]
    return [r["output"] or r["bt_xml"] for r in rs]


CORPUS = _corpus()
TAGS = ["<root>", "</root>", '<root main_tree_to_execute="MainTree">', '<BehaviorTree ID="MainTree">',
        "</BehaviorTree>", "<Sequence>", "</Sequence>", "<Fallback>", "</Fallback>", '<Action ID="GRASP" obj="x"/>',
        '<SubTree ID="MainTree"/>', '<SubTree ID="S" a="{b}" _autoremap="true"/>', "<Inverter>", "</Inverter>",
        '<RetryUntilSuccessful num_attempts="-1">', "</RetryUntilSuccessful>", "<TreeNodesModel>", "<!--",
        "-->", "```xml", "```", "State Analysis:", "scene_analysis:\n  target: [", "<![CDATA[", "]]>", "&amp;",
        "&#0;", "&#x1F600;", "<?xml version='1.0'?>", "<!DOCTYPE x>", "<include path='/etc/passwd'/>"]


def check(text):
    """Run every front-end entry point in every mode; each must return diagnostics with known codes."""
    for mode in ("thesis", "lenient"):
        e = extract(text, mode=mode)
        assert all(isinstance(d, Diagnostic) and d.code in CODES for d in e.diagnostics)
        for xml in {e.xml, text if isinstance(text, str) else None} - {None}:
            pr = parse(xml)
            for dialect in ("btcpp", "thesis_executor"):
                for lexical in ("exact", "lenient"):
                    v = validate(pr.doc, dialect=dialect, lexical=lexical, allowed=["GRASP"],
                                 scene_objects=["x"])
                    assert "internal_error" not in v.codes(), [str(d) for d in v.diagnostics]
                    assert all(d.code in CODES for d in v.diagnostics)
                    if v.runnable:
                        assert v.expanded is not None
                        assert all(n.tag != "SubTree" for n in v.expanded.walk())
                        assert sum(1 for _ in v.expanded.walk()) <= 256


def mutate(data, text):
    ops = data.draw(st.lists(st.sampled_from(["truncate", "duplicate", "shuffle", "delete", "insert", "case"]),
                             min_size=1, max_size=4))
    for op in ops:
        n = len(text)
        i = data.draw(st.integers(0, max(n, 1)))
        j = data.draw(st.integers(i, max(n, i)))
        if op == "truncate":
            text = text[:i]
        elif op == "duplicate":
            text = text[:j] + text[i:j] + text[j:]
        elif op == "shuffle":
            parts = text.split("<")
            perm = data.draw(st.permutations(range(len(parts)))) if len(parts) < 40 else range(len(parts))
            text = "<".join(parts[k] for k in perm)
        elif op == "delete":
            text = text[:i] + text[j:]
        elif op == "insert":
            text = text[:i] + data.draw(st.sampled_from(TAGS)) + text[i:]
        else:
            text = text[:i] + text[i:j].swapcase() + text[j:]
    return text


FAST = settings(max_examples=100, deadline=None, suppress_health_check=list(HealthCheck))
SLOW = settings(max_examples=1000, deadline=None, suppress_health_check=list(HealthCheck))


def _random_text(s):
    @s
    @given(st.one_of(st.text(max_size=400), st.binary(max_size=400),
                     st.lists(st.sampled_from(TAGS) | st.text(max_size=8), max_size=30).map("".join)))
    def run(text):
        check(text)
    run()


def _mutated(s):
    @s
    @given(st.data())
    def run(data):
        check(mutate(data, data.draw(st.sampled_from(CORPUS))))
    run()


def _deep(s):
    @s
    @given(st.integers(1, 400), st.sampled_from(["Sequence", "Inverter", "SubTree", "RetryUntilSuccessful", "a"]),
           st.booleans())
    def run(depth, tag, wrap):
        body = f"<{tag}>" * depth + "<RELEASE/>" + f"</{tag}>" * depth
        check(f'<root><BehaviorTree ID="MainTree">{body}</BehaviorTree></root>' if wrap else body)
    run()


def _huge_and_entities(s):
    @s
    @given(st.integers(0, 300_000), st.sampled_from([
        '<!DOCTYPE a [<!ENTITY a "{x}">]>', '<!DOCTYPE a [<!ENTITY % p SYSTEM "http://x/">%p;]>',
        '<!DOCTYPE a SYSTEM "file:///etc/passwd">', "", '<?xml version="1.0" encoding="latin-1"?>']))
    def run(size, prefix):
        big = "A" * size
        check(prefix + f'<root><BehaviorTree ID="MainTree"><GRASP obj="{big}"/></BehaviorTree></root>')
        check(prefix + '<root><BehaviorTree ID="MainTree"><GRASP obj="&a;"/></BehaviorTree></root>')
    run()


def test_random_text_never_raises():
    _random_text(FAST)


def test_mutated_outputs_never_raise():
    _mutated(FAST)


def test_deep_nesting_never_raises():
    _deep(FAST)


def test_huge_attributes_and_entities_never_raise():
    _huge_and_entities(FAST)


def test_billion_laughs_is_not_expanded():
    lol = "".join(f'<!ENTITY l{i} "{"&l%d;" % (i - 1) * 10 if i else "lol"}">' for i in range(10))
    text = f'<?xml version="1.0"?><!DOCTYPE r [{lol}]><root><BehaviorTree ID="MainTree"><GRASP obj="&l9;"/>' \
           "</BehaviorTree></root>"
    c = compile_output(text, extraction="none", compile_program=False)
    assert c.failure_class == "malformed_xml" and [d.code for d in c.diagnostics] == ["dtd_rejected"]


def test_compile_output_on_corpus_mutations_is_classified():
    @FAST
    @given(st.data())
    def run(data):
        text = mutate(data, data.draw(st.sampled_from(CORPUS)))
        c = compile_output(text, dialect=data.draw(st.sampled_from(["btcpp", "thesis_executor"])),
                           compile_program=False)
        assert (c.failure_class is None) == bool(c.validation and c.validation.runnable)
        if c.failure_class is not None:
            assert c.failure_class in ("no_xml", "malformed_xml", "not_btcpp", "unsupported_node",
                                       "unknown_primitive", "unknown_object", "bad_parameters", "too_large")
    run()


@pytest.mark.slow
def test_slow_fuzz():
    for f in (_random_text, _mutated, _deep, _huge_and_entities):
        f(SLOW)
