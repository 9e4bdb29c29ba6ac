"""bt_compile.parse: safe lxml parsing into the AST (reference for well-formedness: the standard library's
expat parser, which the thesis executor used)."""
import json
import xml.etree.ElementTree as ET

import pytest

from bt_compile.parse import MAX_BYTES, parse
from tests.conftest import EPISODES


def codes(r):
    return [d.code for d in r.diagnostics]


DOC = """<root BTCPP_format="4" main_tree_to_execute="MainTree">
  <!-- a comment -->
  <BehaviorTree ID="MainTree">
    <Sequence name="top">
      <Action ID="GRASP" obj="apple"/>
      <PLACE_ON_TOP obj="table"/>
      <SubTree ID="Sub" target="{x}" _autoremap="true"/>
    </Sequence>
  </BehaviorTree>
  <BehaviorTree ID="Sub">
    <Condition ID="IS_OPEN" obj="{target}"/>
  </BehaviorTree>
  <TreeNodesModel>
    <SubTree ID="Sub"><input_port name="target" default="fridge"/><input_port name="other"/></SubTree>
    <Action ID="GRASP"><input_port name="obj"/></Action>
  </TreeNodesModel>
</root>"""


def test_document_structure():
    r = parse(DOC)
    assert r.ok and r.diagnostics == ()
    d = r.doc
    assert d.main_tree_to_execute == "MainTree" and d.btcpp_format == "4" and d.line == 1
    assert [t.id for t in d.trees] == ["MainTree", "Sub"]
    seq = d.tree("MainTree").root
    assert seq.tag == "Sequence" and seq.name == "top" and seq.line == 4
    a, b, s = seq.children
    assert (a.tag, a.id, a.attrs, a.line) == ("Action", "GRASP", (("obj", "apple"),), 5)
    assert (b.tag, b.id, b.attrs) == ("PLACE_ON_TOP", "PLACE_ON_TOP", (("obj", "table"),))
    assert (s.tag, s.id, s.attrs) == ("SubTree", "Sub", (("target", "{x}"), ("_autoremap", "true")))
    assert d.tree("Sub").root.tag == "Condition"
    assert d.models[0].id == "Sub" and d.models[0].ports == (("target", "fridge"), ("other", None))
    assert d.n_models == 1 and d.n_root_elements == 3


def test_compact_keeps_id_attribute_and_explicit_without_id():
    r = parse('<root><BehaviorTree ID="M"><Sequence><GRASP ID="x" obj="a"/><Action obj="b"/></Sequence>'
              "</BehaviorTree></root>")
    g, a = r.doc.trees[0].root.children
    assert g.id == "GRASP" and g.attr("ID") == "x"
    assert a.id == "" and a.attrs == (("obj", "b"),)


def test_tree_without_id_auto_named():
    r = parse("<root><BehaviorTree><RELEASE/></BehaviorTree><BehaviorTree><RELEASE/></BehaviorTree></root>")
    assert [(t.id, t.explicit_id) for t in r.doc.trees] == [("BehaviorTree_0", False), ("BehaviorTree_1", False)]


def test_tree_children_recorded():
    r = parse('<root><BehaviorTree ID="M"><GRASP obj="a"/><RELEASE/></BehaviorTree>'
              '<BehaviorTree ID="E"/></root>')
    m, e = r.doc.trees
    assert m.root is None and m.n_children == 2 and [n.tag for n in m.nodes] == ["GRASP", "RELEASE"]
    assert e.root is None and e.n_children == 0


def test_include_and_other_elements_recorded():
    r = parse('<root><include path="/etc/passwd"/><Foo/><BehaviorTree ID="M"><RELEASE/></BehaviorTree>'
              "<TreeNodesModel/><TreeNodesModel/></root>")
    assert r.doc.includes == (1,) and r.doc.other_elements == (("Foo", 1),) and r.doc.n_models == 2


@pytest.mark.parametrize("text,code", [
    ("<root><BehaviorTree ID='M'><Sequence></BehaviorTree></root>", "malformed_xml"),
    ("<root><BehaviorTree ID='M'></Root></root>", "malformed_xml"),
    ("plain words", "malformed_xml"),
    ("<root/><root/>", "malformed_xml"),
    ("<root>&undefined;</root>", "malformed_xml"),
    ("<Root><BehaviorTree ID='M'><RELEASE/></BehaviorTree></Root>", "not_root"),
    ("<BehaviorTree ID='M'><RELEASE/></BehaviorTree>", "not_root"),
    ("", "no_xml"),
])
def test_failures(text, code):
    r = parse(text)
    assert r.doc is None and codes(r) == [code]


def test_malformed_line_number():
    r = parse("<root>\n<BehaviorTree ID='M'>\n<Sequence>\n</BehaviorTree>\n</root>")
    assert r.diagnostics[0].code == "malformed_xml" and r.diagnostics[0].line == 4


def test_entity_bomb_and_external_entities_rejected():
    bomb = ('<?xml version="1.0"?><!DOCTYPE lolz [<!ENTITY lol "lol"><!ENTITY lol2 "&lol;&lol;&lol;&lol;">'
            '<!ENTITY lol3 "&lol2;&lol2;&lol2;&lol2;">]><root><BehaviorTree ID="M"><GRASP obj="&lol3;"/>'
            "</BehaviorTree></root>")
    assert codes(parse(bomb)) == ["dtd_rejected"]
    ext = '<!DOCTYPE r [<!ENTITY x SYSTEM "file:///etc/passwd">]><root>&x;</root>'
    assert codes(parse(ext)) == ["dtd_rejected"]


def test_size_and_depth_bounds():
    big = "<root>" + " " * MAX_BYTES + "</root>"
    assert codes(parse(big)) == ["input_too_large"]
    deep = "<root><BehaviorTree ID='M'>" + "<Inverter>" * 70 + "<RELEASE/>" + "</Inverter>" * 70 + "</BehaviorTree></root>"
    assert codes(parse(deep)) == ["xml_too_deep"]
    very_deep = "<root>" + "<a>" * 300 + "</a>" * 300 + "</root>"
    assert codes(parse(very_deep)) == ["xml_too_deep"]
    ok = "<root><BehaviorTree ID='M'>" + "<Inverter>" * 40 + "<RELEASE/>" + "</Inverter>" * 40 + "</BehaviorTree></root>"
    assert parse(ok).ok


def test_xml_declaration_with_encoding():
    r = parse('<?xml version="1.0" encoding="ISO-8859-1"?>\n<root><BehaviorTree ID="M"><GRASP obj="café"/>'
              "</BehaviorTree></root>")
    assert r.ok and r.doc.trees[0].root.attr("obj") == "café"


def test_format_and_text_diagnostics():
    r = parse("<root><BehaviorTree ID='M'><RELEASE/></BehaviorTree></root>")
    assert codes(r) == ["btcpp_format_missing"]
    r = parse("<root BTCPP_format='3'><BehaviorTree ID='M'><RELEASE/></BehaviorTree></root>")
    assert codes(r) == ["btcpp_format_v3"] and r.ok
    r = parse("<root BTCPP_format='4'><BehaviorTree ID='M'><Action>NAVIGATE_TO mousetrap_1</Action>"
              "</BehaviorTree></root>")
    assert codes(r) == ["text_content"] and r.diagnostics[0].severity == "warning"


def test_bytes_and_non_string_input():
    assert parse(b"<root><BehaviorTree ID='M'><RELEASE/></BehaviorTree></root>").ok
    assert codes(parse(None)) == ["no_xml"]
    assert parse("<root>\ud800</root>").doc is None  # lone surrogate: not encodable


def test_well_formedness_agrees_with_expat_on_corpus():
    """lxml's verdict (parsed to a document or malformed) equals xml.etree's on every recorded bt_xml."""
    path = EPISODES / "outputs.jsonl"
    if not path.exists():
        pytest.skip("../shared not available")
    n_bad = 0
    for line in path.read_text().splitlines():
        xml = json.loads(line)["bt_xml"]
        try:
            ET.fromstring(xml)
            expat_ok = True
        except ET.ParseError:
            expat_ok = False
        r = parse(xml)
        ours_ok = not any(c in ("malformed_xml", "no_xml") for c in codes(r))
        assert ours_ok == expat_ok, xml[:200]
        n_bad += not expat_ok
    assert n_bad > 20  # the corpus does contain malformed trees
