"""bt_compile.validate (+ diagnostics, pipeline): every diagnostic code, SubTree expansion, both dialects,
lexical canonicalisation; differential against BehaviorTree.CPP itself (behaviortreepy, BT.CPP 4.8.2)."""
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bt_compile import ast, library, nodes
from bt_compile.diagnostics import CODE_CLASS, CODES, Diagnostic
from bt_compile.parse import parse
from bt_compile.pipeline import compile_output, make_resolve_leaf
from bt_compile.validate import Limits, validate


def R(body, attrs=' BTCPP_format="4" main_tree_to_execute="MainTree"', extra=""):
    return f'<root{attrs}><BehaviorTree ID="MainTree">{body}</BehaviorTree>{extra}</root>'


def V(xml, **kw):
    pr = parse(xml)
    assert pr.doc is not None, pr.diagnostics
    return validate(pr.doc, **kw)


def codes(v):
    return [d.code for d in v.diagnostics]


def errors(v):
    return [d.code for d in v.diagnostics if d.severity == "error"]


def shape(n):
    """(id, attrs, children) of an expanded tree, for compact assertions."""
    return (n.id, tuple(a for a in n.attrs if a[0] != "name"), tuple(shape(c) for c in n.children))


# ---------------------------------------------------------------------------------------------------------
# every stable code is produced by some input (the table is the test: adding a code without a case fails)

TH = {"dialect": "thesis_executor"}
LEN = {"lexical": "lenient"}
DEEP_CHAIN = "".join(
    f'<BehaviorTree ID="T{i}">' + "<Sequence>" * 14 + f'<SubTree ID="T{i + 1}"/>' + "</Sequence>" * 14
    + "</BehaviorTree>" for i in range(5)) + '<BehaviorTree ID="T5"><RELEASE/></BehaviorTree>'
CASES = [
    # (code, text, kwargs for compile_output)
    ("no_xml", "no xml here at all", {}),
    ("no_root_block", "<Sequence><RELEASE/></Sequence>", {}),
    ("fences_removed", "```xml\n" + R("<RELEASE/>") + "\n```", {}),
    ("state_analysis_cut", "x\nState Analysis: fine\n" + R("<RELEASE/>"), {}),
    ("several_root_blocks", R("<RELEASE/>") + R("<RELEASE/>"), {}),
    ("lenient_recovered", '<BehaviorTree ID="MainTree"><RELEASE/></BehaviorTree>', {"extraction": "lenient"}),
    ("scene_analysis_missing", R("<RELEASE/>"), {}),
    ("scene_analysis_invalid", 'scene_analysis:\n  a: "["x"]"\nPlan:\n' + R("<RELEASE/>"), {}),
    ("input_too_large", "<root>" + "x" * 300_000 + "</root>", {}),
    ("malformed_xml", "<root><BehaviorTree></root>", {}),
    ("dtd_rejected", '<!DOCTYPE r [<!ENTITY a "b">]>' + R("<RELEASE/>"), {"extraction": "none"}),
    ("xml_too_deep", R("<Inverter>" * 70 + "<RELEASE/>" + "</Inverter>" * 70), {}),
    ("not_root", '<Root><BehaviorTree ID="M"><RELEASE/></BehaviorTree></Root>', {}),
    ("btcpp_format_missing", R("<RELEASE/>", attrs=""), {}),
    ("btcpp_format_v3", R("<RELEASE/>", attrs=' BTCPP_format="3"'), {}),
    ("text_content", R("<Action ID='RELEASE'>now</Action>"), {}),
    ("include_rejected", R("<RELEASE/>", extra='<include path="x.xml"/>'), {}),
    ("duplicate_models", R("<RELEASE/>", extra="<TreeNodesModel/><TreeNodesModel/>"), {}),
    ("ignored_element", R("<RELEASE/>", extra="<Target/>"), {}),
    ("no_behavior_tree", "<root><Sequence><RELEASE/></Sequence></root>", {}),
    ("tree_child_count", R("<RELEASE/><RELEASE/>"), {}),
    ("tree_id_missing", "<root><BehaviorTree><RELEASE/></BehaviorTree><TreeNodesModel/></root>", {}),
    ("tree_id_is_node", '<root><BehaviorTree ID="Sequence"><RELEASE/></BehaviorTree></root>', {}),
    ("duplicate_tree_id", R("<RELEASE/>", extra='<BehaviorTree ID="MainTree"><RELEASE/></BehaviorTree>'), {}),
    ("main_tree_not_found", R("<RELEASE/>", attrs=' main_tree_to_execute="Other"'), {}),
    ("main_tree_ambiguous", R("<RELEASE/>", attrs="", extra='<BehaviorTree ID="B"><RELEASE/></BehaviorTree>'), {}),
    ("ignored_children", R("<RELEASE/><RELEASE/>"), TH),
    ("missing_id", R('<Action obj="a"/>'), {}),
    ("id_on_compact", R('<GRASP ID="GRASP" obj="a"/>'), {}),
    ("v3_node", R("<SequenceStar><RELEASE/></SequenceStar>"), {}),
    ("unknown_node", R("<Target><RELEASE/></Target>"), {}),
    ("unsupported_node", R("<Inverter><RELEASE/></Inverter>"), TH),
    ("blackboard_unsupported", R('<Script code="x:=1"/>'), {}),
    ("unknown_leaf", R('<Action ID="TOGOVERNER" obj="radio"/>'), {}),
    ("primitive_not_allowed", R('<GRASP obj="a"/>'), {"allowed": ["NAVIGATE_TO"]}),
    ("lexical_rewrite", R('<Action ID="GRAB" obj="a"/>'), LEN),
    ("missing_parameter", R("<GRASP/>"), {}),
    ("unexpected_parameter", R('<GRASP obj="a" object="a"/>'), {}),
    ("bad_parameter_value", R('<RetryUntilSuccessful num_attempts="abc"><RELEASE/></RetryUntilSuccessful>'), {}),
    ("empty_parameter", R('<GRASP obj=""/>'), {}),
    ("unknown_object", R('<GRASP obj="unicorn"/>'), {"scene_objects": ["apple"]}),
    ("child_count", R("<Inverter/>"), {}),
    ("child_count_tick", R("<IfThenElse><RELEASE/></IfThenElse>"), {}),
    ("reactive_sequence_child", R('<ReactiveSequence><Action ID="RELEASE"/></ReactiveSequence>'), {}),
    ("ignored_leaf_children", R('<Action ID="RELEASE"><Target/></Action>'), TH),
    ("subtree_not_found", R('<SubTree ID="Nope"/>'), {}),
    ("subtree_recursion", R('<SubTree ID="MainTree"/>'), {}),
    ("subtree_missing_port", R('<SubTree ID="S"/>', extra='<BehaviorTree ID="S"><GRASP obj="{p}"/></BehaviorTree>'
                                '<TreeNodesModel><SubTree ID="S"><input_port name="p"/></SubTree></TreeNodesModel>'),
     {}),
    ("thesis_parallel_threshold", R("<Parallel><RELEASE/></Parallel>"), TH),
    ("too_many_nodes", R("<Sequence>" + "<RELEASE/>" * 300 + "</Sequence>"), {}),
    ("too_deep", R('<SubTree ID="T0"/>', extra=DEEP_CHAIN), {}),
]


@pytest.mark.parametrize("code,text,kw", CASES, ids=[c[0] for c in CASES])
def test_code_is_produced(code, text, kw):
    c = compile_output(text, compile_program=False, **kw)
    assert code in [d.code for d in c.diagnostics], [str(d) for d in c.diagnostics]
    for d in c.diagnostics:
        assert d.code in CODES and d.code != "internal_error"
        if d.code == code and d.severity == "error":
            assert d.failure_class == CODE_CLASS[code]


def test_every_code_has_a_case():
    special = {"no_document", "internal_error", "compile_failed"}  # tested separately below / never expected
    assert {c[0] for c in CASES} | special == set(CODES)


def test_no_document():
    v = validate(None)
    assert codes(v) == ["no_document"] and not v.ok and not v.runnable and v.failure_class == "malformed_xml"


def test_compile_failed_is_classified():
    pytest.importorskip("bt_compile.program")
    c = compile_output(R("<Sequence>" + "<RELEASE/>" * 20 + "</Sequence>"), bucket=16)
    assert "compile_failed" in [d.code for d in c.diagnostics] and c.failure_class == "too_large"
    assert c.program is None


def test_failure_classes():
    for text, kw, klass in [
        ("nothing", {}, "no_xml"),
        ("<root><x></root>", {}, "malformed_xml"),
        ("<root><Sequence/></root>", {}, "not_btcpp"),
        (R("<ReactiveSequence><RELEASE/></ReactiveSequence>"), TH, "unsupported_node"),
        (R('<Action ID="TOGOVERNER"/>'), {}, "unknown_primitive"),
        (R('<GRASP obj="a" destination="b"/>'), {}, "bad_parameters"),
        (R('<GRASP obj="z"/>'), {"scene_objects": ["a"]}, "unknown_object"),
        (R("<Sequence>" + "<RELEASE/>" * 300 + "</Sequence>"), {}, "too_large"),
    ]:
        c = compile_output(text, compile_program=False, **kw)
        assert c.failure_class == klass, (text, [str(d) for d in c.diagnostics])


# ---------------------------------------------------------------------------------------------------------
# main tree selection (btcpp-semantics §2.1)

def test_main_tree_selection_btcpp():
    two = '<root><BehaviorTree ID="A"><RELEASE/></BehaviorTree><BehaviorTree ID="B"><GRASP obj="x"/></BehaviorTree></root>'
    assert V(two.replace("<root>", '<root main_tree_to_execute="B">')).main_tree == "B"
    assert "main_tree_ambiguous" in codes(V(two))
    single = '<root><BehaviorTree><RELEASE/></BehaviorTree></root>'
    v = V(single)
    assert v.runnable and v.main_tree == "BehaviorTree_0"
    dup = '<root><BehaviorTree ID="A"><RELEASE/></BehaviorTree><BehaviorTree ID="A"><GRASP obj="x"/></BehaviorTree></root>'
    v = V(dup)
    assert v.main_tree == "A" and v.expanded.id == "GRASP" and "duplicate_tree_id" in codes(v)


def test_main_tree_selection_thesis():
    # main_tree_to_execute defaults to MainTree, which must exist with an explicit ID
    v = V('<root><BehaviorTree ID="Main"><RELEASE/></BehaviorTree></root>', **TH)
    assert not v.runnable and "main_tree_not_found" in errors(v)
    v = V('<root><BehaviorTree><RELEASE/></BehaviorTree></root>', **TH)
    assert not v.runnable
    # only the first child is used; the others are ignored
    v = V(R('<GRASP obj="a"/><Inverter/>'), **TH)
    assert v.runnable and v.expanded.id == "GRASP" and "ignored_children" in codes(v)
    v = V(R(""), **TH)
    assert not v.runnable and "tree_child_count" in errors(v)


def test_structure_checked_in_every_tree_btcpp_but_ports_only_in_used_trees():
    unused = '<BehaviorTree ID="Unused"><Target><RELEASE/></Target></BehaviorTree>'
    v = V(R("<RELEASE/>", attrs=' main_tree_to_execute="MainTree"', extra=unused))
    assert not v.runnable and "unknown_node" in errors(v)
    for body in ['<GRASP obj="a" bogus="1"/>', '<RELEASE ID="RELEASE"/>', '<RELEASE _skipIf="x==1"/>',
                 '<Script code="x:=1"/>', "<IfThenElse><RELEASE/></IfThenElse>"]:
        unused = f'<BehaviorTree ID="Unused">{body}</BehaviorTree>'
        v = V(R("<RELEASE/>", attrs=' main_tree_to_execute="MainTree"', extra=unused))
        assert v.runnable and v.ok, body
    # the thesis executor never looks at unused trees
    v = V(R("<RELEASE/>", extra=unused), **TH)
    assert v.runnable


# ---------------------------------------------------------------------------------------------------------
# SubTree expansion

SUB = '<BehaviorTree ID="Pick"><Sequence><NAVIGATE_TO obj="{item}"/><GRASP obj="{item}"/></Sequence></BehaviorTree>'


def test_subtree_literal_and_reference_remap():
    v = V(R('<Sequence><SubTree ID="Pick" item="apple"/><PLACE_ON_TOP obj="table"/></Sequence>', extra=SUB))
    assert v.runnable, v.diagnostics
    assert shape(v.expanded) == ("Sequence", (), (
        ("Sequence", (), (("NAVIGATE_TO", (("obj", "apple"),), ()), ("GRASP", (("obj", "apple"),), ()))),
        ("PLACE_ON_TOP", (("obj", "table"),), ())))
    assert all(n.tag != "SubTree" for n in v.expanded.walk())


def test_subtree_chain_and_equals_shorthand():
    outer = '<BehaviorTree ID="Outer"><SubTree ID="Pick" item="{thing}"/></BehaviorTree>'
    v = V(R('<SubTree ID="Outer" thing="cup"/>', extra=outer + SUB))
    assert [a for n in v.expanded.walk() for a in n.attrs] == [("obj", "cup"), ("obj", "cup")]
    v = V(R('<SubTree ID="Mid" item="mug"/>', extra='<BehaviorTree ID="Mid"><SubTree ID="Pick" item="{=}"/>'
                                                 '</BehaviorTree>' + SUB))
    assert [a for n in v.expanded.walk() for a in n.attrs] == [("obj", "mug"), ("obj", "mug")]


def test_subtree_without_remap_is_a_blackboard_reference():
    v = V(R('<SubTree ID="Pick"/>', extra=SUB))
    assert not v.runnable and "blackboard_unsupported" in errors(v)


def test_autoremap_and_model_defaults():
    outer = '<BehaviorTree ID="Outer"><SubTree ID="Pick" _autoremap="true"/></BehaviorTree>'
    v = V(R('<SubTree ID="Outer" item="pear"/>', extra=outer.replace('ID="Outer">', 'ID="Outer">') + SUB))
    # Outer's scope has item=pear only through its own remap; Pick autoremaps to Outer's keys
    assert [a for n in v.expanded.walk() for a in n.attrs] == [("obj", "pear"), ("obj", "pear")]
    model = '<TreeNodesModel><SubTree ID="Pick"><input_port name="item" default="plum"/></SubTree></TreeNodesModel>'
    v = V(R('<SubTree ID="Pick"/>', extra=SUB + model))
    assert v.runnable and [a for n in v.expanded.walk() for a in n.attrs] == [("obj", "plum"), ("obj", "plum")]
    v = V(R('<SubTree ID="Pick" item="fig"/>', extra=SUB + model))
    assert [a for n in v.expanded.walk() for a in n.attrs] == [("obj", "fig"), ("obj", "fig")]


def test_recursion_direct_and_indirect():
    v = V(R('<SubTree ID="A"/>', extra='<BehaviorTree ID="A"><SubTree ID="A"/></BehaviorTree>'))
    assert "subtree_recursion" in errors(v) and not v.runnable
    v = V(R('<SubTree ID="A"/>', extra='<BehaviorTree ID="A"><Sequence><RELEASE/><SubTree ID="B"/></Sequence>'
                                      '</BehaviorTree><BehaviorTree ID="B"><SubTree ID="A"/></BehaviorTree>'))
    d = [x for x in v.diagnostics if x.code == "subtree_recursion"]
    assert d and "MainTree -> A -> B -> A" in d[0].message
    for dialect in ("btcpp", "thesis_executor"):
        assert not V(R('<SubTree ID="MainTree"/>'), dialect=dialect).runnable


def test_exponential_subtree_fanout_is_bounded():
    trees = "".join(f'<BehaviorTree ID="T{i}"><Sequence><SubTree ID="T{i + 1}"/><SubTree ID="T{i + 1}"/></Sequence>'
                    "</BehaviorTree>" for i in range(40)) + '<BehaviorTree ID="T40"><RELEASE/></BehaviorTree>'
    v = V(R('<SubTree ID="T0"/>', extra=trees))
    assert "too_many_nodes" in errors(v) and v.expanded is None


def test_thesis_subtree_substitution_falls_through():
    # the executor substitutes {param} from every enclosing SubTree's attributes (no _autoremap needed)
    outer = '<BehaviorTree ID="Outer"><SubTree ID="Pick"/></BehaviorTree>'
    v = V(R('<SubTree ID="Outer" item="kiwi"/>', extra=outer + SUB), **TH)
    assert v.runnable and [a for n in v.expanded.walk() for a in n.attrs] == [("obj", "kiwi"), ("obj", "kiwi")]
    # btcpp needs _autoremap for the same tree
    assert not V(R('<SubTree ID="Outer" item="kiwi"/>', extra=outer + SUB)).runnable


# ---------------------------------------------------------------------------------------------------------
# thesis executor dialect

@pytest.mark.parametrize("body", [
    "<ReactiveSequence><RELEASE/></ReactiveSequence>", "<ReactiveFallback><RELEASE/></ReactiveFallback>",
    '<Condition ID="IS_OPEN" obj="a"/>', "<IfThenElse><RELEASE/><RELEASE/></IfThenElse>",
    "<Inverter><RELEASE/></Inverter>", "<ForceSuccess><RELEASE/></ForceSuccess>",
    "<ForceFailure><RELEASE/></ForceFailure>", '<Repeat num_cycles="2"><RELEASE/></Repeat>',
    "<Root><RELEASE/></Root>", "<MainTree><RELEASE/></MainTree>", '<PUSH obj="box"/>', '<GRAB obj="a"/>',
    '<Sequence><GRASP obj="a"/><Target>x</Target></Sequence>', "<SequenceStar><RELEASE/></SequenceStar>",
])
def test_thesis_parse_failures(body):
    v = V(R(body), **TH)
    assert not v.runnable and v.failure_class == "unsupported_node", v.diagnostics


@pytest.mark.parametrize("body", [
    '<Action ID="SET_ON" obj="table"/>', '<Action ID="PUSH" obj="box"/>', '<Action obj="x"/>',
    '<Action ID="OPEN"/>', '<Sequence><Action ID="GRASP" obj="a"><Target>ignored</Target></Action></Sequence>',
    '<Sequence><GRASP obj="a"/><RELEASE/><PLACE_NEAR_HEATING_ELEMENT obj="stove"/></Sequence>',
    '<RetryUntilSuccessful num_attempts="3"><GRASP obj="a"/></RetryUntilSuccessful>',
    '<Timeout timeout_sec="2.5"><GRASP obj="a"/></Timeout>', '<Sequence/>', '<Fallback/>',
    '<Parallel success_threshold="1"><RELEASE/><RELEASE/></Parallel>', '<GRASP obj="a" _skipIf="x"/>',
])
def test_thesis_runnable(body):
    v = V(R(body), **TH)
    assert v.runnable, v.diagnostics
    assert all(n.tag != "SubTree" and n.id not in ("Timeout",) for n in v.expanded.walk())


def test_namespaces_btcpp_ignores_thesis_rejects():
    xml = '<root xmlns="urn:x" main_tree_to_execute="MainTree"><BehaviorTree ID="MainTree"><RELEASE/></BehaviorTree></root>'
    assert V(xml).runnable
    v = V(xml, **TH)
    assert not v.runnable and v.failure_class == "unsupported_node"


def test_thesis_condition_as_action_fails_at_tick():
    v = V(R('<Action ID="IS_OPEN" obj="fridge"/>'), **TH)
    assert v.runnable and errors(v) == ["unknown_leaf"]
    assert make_resolve_leaf("exact", "thesis_executor")(v.expanded) == (nodes.Kind.ACTION, -1)
    assert make_resolve_leaf("exact", "btcpp")(v.expanded) == (nodes.Kind.CONDITION, 100)


def test_thesis_unknown_action_is_an_error_but_runnable():
    v = V(R('<Action ID="SET_ON" obj="table"/>'), **TH)
    assert v.runnable and not v.ok and v.error_class == "unknown_primitive" and v.failure_class is None
    assert "lexical_rewrite" in codes(v) and v.rewrites[0].canonical == "PLACE_ON_TOP"
    assert v.expanded.id == "SET_ON" and make_resolve_leaf("exact")(v.expanded) == (nodes.Kind.ACTION, -1)
    v = V(R('<Action ID="SET_ON" obj="table"/>'), lexical="lenient", **TH)
    assert v.runnable and v.expanded.id == "PLACE_ON_TOP"


@pytest.mark.parametrize("body", [
    '<RetryUntilSuccessful num_attempts="abc"><RELEASE/></RetryUntilSuccessful>',
    '<RetryUntilSuccessful num_attempts="2.0"><RELEASE/></RetryUntilSuccessful>',
    '<RetryUntilSuccessful num_attempts="{n}"><RELEASE/></RetryUntilSuccessful>',
    '<Timeout timeout_sec="ten"><RELEASE/></Timeout>',
    '<Parallel success_threshold="all"><RELEASE/></Parallel>',
])
def test_thesis_python_conversions_fail_the_parse(body):
    v = V(R(body), **TH)
    assert not v.runnable and v.failure_class == "bad_parameters"


def test_thesis_rewrites_into_btcpp_equivalents():
    v = V(R('<Timeout timeout_sec="5"><GRASP obj="a"/></Timeout>'), **TH)
    assert shape(v.expanded) == ("GRASP", (("obj", "a"),), ())
    v = V(R('<RetryUntilSuccessful><GRASP obj="a"/></RetryUntilSuccessful>'), **TH)
    assert shape(v.expanded) == ("RetryUntilSuccessful", (("num_attempts", "-1"),), (("GRASP", (("obj", "a"),), ()),))
    v = V(R("<Parallel><RELEASE/><GRASP obj='a'/></Parallel>"), **TH)
    assert shape(v.expanded) == ("Sequence", (), (("ForceSuccess", (), (("RELEASE", (), ()),)),
                                                  ("ForceSuccess", (), (("GRASP", (("obj", "a"),), ()),))))
    v = V(R("<Parallel success_threshold='1'><RELEASE/><RELEASE/><RELEASE/></Parallel>"), **TH)
    assert shape(v.expanded)[:2] == ("ParallelAll", (("max_failures", "3"),))
    assert V(R("<Sequence/>"), **TH).expanded.id == "AlwaysSuccess"
    assert V(R("<Fallback/>"), **TH).expanded.id == "AlwaysFailure"


# ---------------------------------------------------------------------------------------------------------
# leaves, parameters, lexical canonicalisation

def test_bridge_parameter_rules():
    v = V(R('<GRASP target="cup"/>'))
    assert v.runnable and shape(v.expanded) == ("GRASP", (("obj", "cup"),), ())
    v = V(R('<PLACE_INSIDE dest="fridge"/>'))
    assert v.runnable and shape(v.expanded) == ("PLACE_INSIDE", (("obj", "fridge"),), ())
    v = V(R('<PLACE_INSIDE dest="fridge" obj="milk"/>'))
    assert shape(v.expanded) == ("PLACE_INSIDE", (("obj", "milk"), ("dest", "fridge")), ())
    v = V(R('<GRASP obj="a" object="b"/>'), **TH)  # the executor ignores unknown attributes
    assert v.runnable and shape(v.expanded) == ("GRASP", (("obj", "a"),), ())
    assert not V(R('<GRASP obj="a" object="b"/>')).runnable  # BT.CPP: not a declared port
    v = V(R('<Condition ID="IS_INSIDE" obj="milk" target="fridge"/>'))
    assert v.runnable and shape(v.expanded) == ("IS_INSIDE", (("obj", "milk"), ("dest", "fridge")), ())
    assert make_resolve_leaf()(v.expanded) == (nodes.Kind.CONDITION, library.leaf_id("IS_INSIDE"))


def test_two_param_placement_forms():
    xml = R('<Action ID="PUT_IN" obj="bottle" dest="fridge"/>')
    v = V(xml, lexical="lenient")
    assert v.runnable and shape(v.expanded) == ("PLACE_INSIDE", (("obj", "fridge"),), ())
    assert [r.kind for r in v.rewrites] == ["synonym", "two_param"]
    v = V(R('<PLACE_INSIDE obj="bottle" container="fridge"/>'), lexical="lenient")
    assert v.runnable and shape(v.expanded) == ("PLACE_INSIDE", (("obj", "fridge"),), ())
    v = V(R('<PLACE_INSIDE obj="bottle" container="fridge"/>'))  # exact: only reported
    assert not v.runnable and "lexical_rewrite" in codes(v) and "unexpected_parameter" in errors(v)
    v = V(R('<PLACE_INSIDE obj="bottle" container="fridge"/>'), **TH)
    assert v.runnable and shape(v.expanded) == ("PLACE_INSIDE", (("obj", "bottle"),), ())


def test_lexical_exact_reports_without_applying():
    v = V(R('<Sequence><grab obj="a"/><Action ID="Place_On_Top" obj="t"/></Sequence>'))
    assert not v.runnable and [r.kind for r in v.rewrites] == ["synonym", "case"]
    v = V(R('<Sequence><grab obj="a"/><Action ID="Place_On_Top" obj="t"/></Sequence>'), **LEN)
    assert v.runnable and [n.id for n in v.expanded.walk()] == ["Sequence", "GRASP", "PLACE_ON_TOP"]
    assert [n.tag for n in v.expanded.walk()] == ["Sequence", "GRASP", "Action"]
    assert all(d.severity == "info" for d in v.diagnostics if d.code == "lexical_rewrite")


def test_allowed_and_scene_objects():
    xml = R('<Sequence><NAVIGATE_TO obj="radio"/><TOGGLE_ON obj="radio"/></Sequence>')
    assert V(xml, allowed="[NAVIGATE_TO(obj), TOGGLE_ON(obj)]").ok
    v = V(xml, allowed=["NAVIGATE_TO"])
    assert errors(v) == ["primitive_not_allowed"] and not v.runnable
    v = V(xml, allowed=["NAVIGATE_TO"], **TH)
    assert errors(v) == ["primitive_not_allowed"] and v.runnable  # the executor never checked
    assert V(xml, scene_objects=["radio", "table"]).ok
    assert errors(V(xml, scene_objects=["table"])) == ["unknown_object", "unknown_object"]


@pytest.mark.parametrize("body,ok", [
    ('<RetryUntilSuccessful num_attempts="3"><RELEASE/></RetryUntilSuccessful>', True),
    ('<RetryUntilSuccessful num_attempts="abc"><RELEASE/></RetryUntilSuccessful>', False),
    ('<Timeout msec="-5"><RELEASE/></Timeout>', False),
    ('<Timeout msec="100"><RELEASE/></Timeout>', True),
    ('<Delay delay_msec="1.5"><RELEASE/></Delay>', True),
    ('<RunOnce then_skip="maybe"><RELEASE/></RunOnce>', False),
    ('<Parallel success_threshold="1"><RELEASE/></Parallel>', False),
    ('<Parallel success_count="1"><RELEASE/></Parallel>', True),
    ("<RetryUntilSuccessful><RELEASE/></RetryUntilSuccessful>", False),  # BT.CPP: Missing parameter at tick
])
def test_builtin_ports(body, ok):
    assert V(R(body)).runnable == ok


def test_canonical_literals_in_expanded_tree():
    v = V(R('<Delay delay_msec="1.5"><RunOnce then_skip="True"><RELEASE/></RunOnce></Delay>'))
    assert shape(v.expanded) == ("Delay", (("delay_msec", "1"),), (("RunOnce", (("then_skip", "true"),),
                                                                     (("RELEASE", (), ()),)),))


def test_limits_configurable():
    xml = R("<Sequence>" + "<RELEASE/>" * 10 + "</Sequence>")
    assert V(xml).runnable
    assert "too_many_nodes" in errors(V(xml, limits=Limits(max_nodes=5)))
    assert "too_deep" in errors(V(R("<Inverter><Inverter><RELEASE/></Inverter></Inverter>"),
                                  limits=Limits(max_depth=2)))


def test_bad_arguments_never_raise():
    assert validate(parse(R("<RELEASE/>")).doc, dialect="nonsense", lexical="weird").runnable
    assert validate(parse(R("<RELEASE/>")).doc, allowed=3, scene_objects=4.5).runnable
    assert isinstance(validate(ast.Document(trees=())).diagnostics[0], Diagnostic)


def test_pipeline_compiles_and_exposes_both_flags():
    pytest.importorskip("bt_compile.program")
    c = compile_output(R('<Sequence><NAVIGATE_TO obj="radio"/><Action ID="TOGOVERNER" obj="radio"/></Sequence>'),
                       dialect="thesis_executor", resolve_arg=lambda k, v: 7 if v == "radio" else -2)
    assert c.runnable and c.has_diagnostics and c.failure_class is None and c.error_class == "unknown_primitive"
    import numpy as np
    leaf_id = np.asarray(c.program.leaf_id)
    assert list(leaf_id[:3]) == [-1, library.leaf_id("NAVIGATE_TO"), library.UNKNOWN_LEAF]
    assert list(np.asarray(c.program.args)[1]) == [7, -1]
    c = compile_output(R('<Action ID="TOGOVERNER" obj="radio"/>'))
    assert not c.runnable and c.failure_class == "unknown_primitive"


# ---------------------------------------------------------------------------------------------------------
# differential: BehaviorTree.CPP itself decides which trees build

bt = pytest.importorskip("behaviortreepy")

#: our blocking codes for trees BT.CPP builds (it only fails them later, at tick time, or we do not model them)
TICK_TIME_OR_UNMODELLED = {"child_count_tick", "missing_parameter", "blackboard_unsupported"}


def btcpp_builds(xml: str) -> bool:
    f = bt.BehaviorTreeFactory()
    f.register_simple_action("RELEASE", lambda n: bt.NodeStatus.SUCCESS)
    f.register_simple_condition("IS_HAND_EMPTY", lambda n: bt.NodeStatus.SUCCESS)
    try:
        f.create_tree_from_text(xml)
        return True
    except Exception:
        return False


GOOD_LEAVES = ["<RELEASE/>", '<Action ID="RELEASE"/>', '<Condition ID="IS_HAND_EMPTY"/>', "<IS_HAND_EMPTY/>",
               "<AlwaysSuccess/>", "<AlwaysFailure/>", '<Sleep msec="5"/>', '<RELEASE name="n1"/>',
               '<SubTree ID="Sub"/>']
BAD_LEAVES = ["<FOO/>", '<Action ID="FOO"/>', "<Action/>", '<RELEASE ID="RELEASE"/>', '<RELEASE obj="x"/>',
              '<SubTree ID="Missing"/>', '<Sleep msec="-1"/>', "<RELEASE><RELEASE/></RELEASE>", "<Sleep/>",
              '<RELEASE _skipIf="x==1"/>']
GOOD_CONTROLS = ["Sequence", "Fallback", "ReactiveSequence", "ReactiveFallback", "SequenceWithMemory", "Parallel",
                 'Parallel success_count="1"', "ParallelAll"]
BAD_CONTROLS = ["IfThenElse", "WhileDoElse", "SequenceStar", "Bogus", 'Parallel success_threshold="1"',
                'Control ID="Sequence"', "Control"]
GOOD_DECORATORS = ['Inverter', 'ForceSuccess', 'ForceFailure', 'RetryUntilSuccessful num_attempts="2"',
                   'Repeat num_cycles="2"', 'Timeout msec="10"', 'Delay delay_msec="1"', 'KeepRunningUntilFailure',
                   'RunOnce', 'Decorator ID="Inverter"']
BAD_DECORATORS = ['RetryUntilSuccessful num_attempts="x"', 'Inverter foo="1"', "RetryUntilSuccessful",
                  'Timeout msec="-3"']
LEAVES = GOOD_LEAVES * 3 + BAD_LEAVES
CONTROLS = GOOD_CONTROLS * 3 + BAD_CONTROLS
DECORATORS = GOOD_DECORATORS * 3 + BAD_DECORATORS


def _tree():
    leaf = st.sampled_from(LEAVES)

    def extend(children):
        ctrl = st.builds(lambda t, cs: f"<{t}>{''.join(cs)}</{t.split()[0]}>", st.sampled_from(CONTROLS),
                         st.lists(children, min_size=0, max_size=3))
        deco = st.builds(lambda t, cs: f"<{t}>{''.join(cs)}</{t.split()[0]}>", st.sampled_from(DECORATORS),
                         st.lists(children, min_size=0, max_size=2))
        return ctrl | deco
    return st.recursive(leaf, extend, max_leaves=8)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(main=_tree(), sub=_tree(), main_attr=st.sampled_from([True, True, True, False]))
def test_differential_against_btcpp(main, sub, main_attr):
    sub = sub.replace('<SubTree ID="Sub"/>', "<RELEASE/>")  # no recursion: BT.CPP 4.8.2 segfaults on it
    attrs = ' BTCPP_format="4"' + (' main_tree_to_execute="MainTree"' if main_attr else "")
    xml = f'<root{attrs}><BehaviorTree ID="MainTree">{main}</BehaviorTree><BehaviorTree ID="Sub">{sub}</BehaviorTree></root>'
    ours = V(xml)
    ref = btcpp_builds(xml)
    blocking = {d.code for d in ours.diagnostics if d.severity == "error" and d.blocking}
    if not ref:
        assert not ours.runnable, xml  # never accept what BT.CPP rejects
    else:
        assert ours.runnable or blocking <= TICK_TIME_OR_UNMODELLED, (xml, blocking)


@pytest.mark.parametrize("xml", [
    R("<RELEASE/>"), R("<Sequence><RELEASE/><IS_HAND_EMPTY/></Sequence>"),
    R('<Action ID="Sequence"><RELEASE/></Action>'), R('<Condition ID="RELEASE"/>'),
    R('<Parallel success_threshold="1"><RELEASE/></Parallel>'), R("<SequenceStar><RELEASE/></SequenceStar>"),
    R('<RetryUntilSuccesful num_attempts="3"><RELEASE/></RetryUntilSuccesful>'),
    '<root BTCPP_format="4"><BehaviorTree><RELEASE/></BehaviorTree></root>',
    '<root BTCPP_format="4"><BehaviorTree><RELEASE/></BehaviorTree><TreeNodesModel/></root>',
    '<root BTCPP_format="4"><BehaviorTree ID="A"><RELEASE/></BehaviorTree><BehaviorTree ID="B"><RELEASE/></BehaviorTree></root>',
    '<root BTCPP_format="4"><BehaviorTree ID="A"><RELEASE/></BehaviorTree><TreeNodesModel/><TreeNodesModel/></root>',
    '<root BTCPP_format="4"><BehaviorTree ID="Sequence"><RELEASE/></BehaviorTree></root>',
    R('<SubTree ID="S" x="1"/>', extra='<BehaviorTree ID="S"><RELEASE/></BehaviorTree>'),
    R('<SubTree ID="S"><RELEASE/></SubTree>', extra='<BehaviorTree ID="S"><RELEASE/></BehaviorTree>'),
    R('<ReactiveSequence><Action ID="RELEASE"/></ReactiveSequence>'),
    R('<ReactiveSequence><Condition ID="IS_HAND_EMPTY"/><RELEASE/></ReactiveSequence>'),
    R('<ReactiveSequence><IS_HAND_EMPTY/><RELEASE/></ReactiveSequence>'),
    R('<ReactiveFallback><Action ID="RELEASE"/></ReactiveFallback>'),
    R("<ReactiveSequence><AsyncSequence><RELEASE/></AsyncSequence><AsyncSequence><RELEASE/></AsyncSequence>"
      "</ReactiveSequence>"),
    '<root xmlns="urn:x" BTCPP_format="4"><BehaviorTree ID="MainTree"><RELEASE/></BehaviorTree></root>',
    R('<b:RELEASE xmlns:b="urn:b"/>'), R("<RELEASE/>", extra='<include path="nope.xml"/>'),
    R("<RELEASE/>", extra="<Foo/>"), R('<RELEASE _description="x" _uid="3"/>'),
    R('<Sequence _autoremap="true"><RELEASE/></Sequence>'),
    R("<RELEASE/>", extra='<BehaviorTree ID="U"><RELEASE ID="RELEASE"/></BehaviorTree>'),
    R("<RELEASE/>", extra='<BehaviorTree ID="U"><IfThenElse><RELEASE/></IfThenElse></BehaviorTree>'),
    R("<RELEASE/>", extra='<BehaviorTree ID="U"><Inverter/></BehaviorTree>'),
    R("<RELEASE/>", extra='<BehaviorTree ID="U"><Action/></BehaviorTree>'),
    R("<RELEASE/>", extra='<BehaviorTree ID="U"><RELEASE foo="1"/></BehaviorTree>'),
    R('<RELEASE ID="RELEASE"/>'),
])
def test_documents_against_btcpp(xml):
    ours = V(xml)
    assert ours.runnable == btcpp_builds(xml), ours.diagnostics


def test_builtin_registry_matches_btcpp():
    """Every name nodes.BUILTINS registers is recognised by BT.CPP, and the v3 / later-version names are not."""
    def recognised(name):
        f = bt.BehaviorTreeFactory()
        try:
            f.create_tree_from_text(f'<root BTCPP_format="4"><BehaviorTree ID="M"><{name}/></BehaviorTree></root>')
            return True
        except Exception as exc:
            return "not recognized" not in str(exc)
    for name in nodes.BUILTINS:
        assert recognised(name), name
    for name in list(nodes.V3_NAMES) + ["TryCatch", "ManualSelector", "Switch7"]:
        assert not recognised(name), name


def test_code_table_documents_every_code():
    import re as _re

    import bt_compile.diagnostics as D
    documented = set(_re.findall(r"^\| ``(\w+)`` \|", D.__doc__, _re.M))
    assert documented == set(CODES)
    assert set(CODE_CLASS.values()) - {None} <= set(D.CLASS_ORDER)


# ---------------------------------------------------------------------------------------------------------
# blackboard nodes and script attributes: not executed yet, rejected with one clear code (issue #2 §5)

BLACKBOARD_BODIES = {
    **{f"Switch{n}": f'<Switch{n} variable="{{v}}" ' + " ".join(f'case_{i}="{i}"' for i in range(1, n + 1))
       + ">" + "<AlwaysSuccess/>" * (n + 1) + f"</Switch{n}>" for n in range(2, 7)},
    "Script": '<Script code="x := 1"/>',
    "ScriptCondition": '<ScriptCondition code="x == 1"/>',
    "SetBlackboard": '<SetBlackboard value="1" output_key="x"/>',
    "UnsetBlackboard": '<UnsetBlackboard key="x"/>',
    "Precondition": '<Precondition if="x == 1" else="FAILURE"><AlwaysSuccess/></Precondition>',
    "LoopInt": '<LoopInt queue="1;2" value="{x}"><AlwaysSuccess/></LoopInt>',
    "SkipUnlessUpdated": '<SkipUnlessUpdated entry="x"><AlwaysSuccess/></SkipUnlessUpdated>',
    "WasEntryUpdated": '<WasEntryUpdated entry="x"/>',
    **{attr: f'<AlwaysSuccess {attr}="x == 1"/>' for attr in nodes.SCRIPT_ATTRS},
}


@pytest.mark.parametrize("what", list(BLACKBOARD_BODIES))
def test_blackboard_constructs_are_rejected_clearly(what):
    body = BLACKBOARD_BODIES[what]
    c = compile_output(R(f"<Sequence>\n{body}</Sequence>"))
    assert c.program is None and c.failure_class == "unsupported_node"
    errs = [d for d in c.diagnostics if d.severity == "error"]
    assert errs and all(d.code == "blackboard_unsupported" for d in errs), [str(d) for d in errs]
    assert any(d.line == 2 and what in d.message for d in errs), [str(d) for d in errs]


def test_blackboard_nodes_do_not_compile():
    from bt_compile import program

    for name, body in BLACKBOARD_BODIES.items():
        if name.startswith("_"):
            continue
        root = parse(R(body)).doc.trees[0].root
        with pytest.raises(program.CompileError) as exc:
            program.compile_tree(root, resolve_leaf=lambda n: (1, 0))
        assert exc.value.code == "unsupported_node"
