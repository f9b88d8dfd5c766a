"""The structure-aware XML mutator of the fuzz harnesses (fuzz/xml_mutator.py): every tree edit
gives well-formed XML that differs from its input in the way the edit says; input that is not
XML, output over the bound and one call in five go to libFuzzer's byte mutator; the XML
targets use it."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest
from lxml import etree

from fuzz.targets import TARGETS
from fuzz.xml_mutator import KINDS, crossover_xml, mutate_xml, tree_edit

ROOT = Path(__file__).resolve().parents[1]
UED = (ROOT / "facecast" / "schemas" / "ued" / "pc.xml").read_bytes()


def _tree(data: bytes) -> etree._Element:
    return etree.fromstring(data, etree.XMLParser(resolve_entities=False, no_network=True))


def _elements(root) -> list:
    return [e for e in root.iter() if isinstance(e.tag, str)]


def _shape(root) -> list[tuple]:
    return [(e.tag, dict(e.attrib), (e.text or "").strip()) for e in _elements(root)]


def _never(data: bytes, max_size: int) -> bytes:
    raise AssertionError("the byte mutator was called")


@pytest.mark.parametrize("kind", KINDS)
def test_every_tree_edit_gives_well_formed_xml_that_differs(kind):
    before = _tree(UED)
    changed = 0
    for seed in range(1, 30):
        out = tree_edit(UED, seed, kind)
        assert out is not None, (kind, seed)
        after = _tree(out)  # well formed, or this raises
        assert after.tag == before.tag  # the root is never removed or renamed
        changed += _shape(after) != _shape(before)
    # a swap, shuffle or rename may pick two equal elements or the same tag: most seeds change
    assert changed >= 20, kind


def test_the_edits_do_what_they_say():
    n = len(_elements(_tree(UED)))
    assert len(_elements(_tree(tree_edit(UED, 7, "delete")))) < n
    assert len(_elements(_tree(tree_edit(UED, 7, "duplicate")))) > n
    repeated = [len(_elements(_tree(tree_edit(UED, s, "repeat")))) - n for s in range(1, 20)]
    assert max(repeated) >= 31  # a subtree repeated past the counts a reader expects
    attrs = sum(len(e.attrib) for e in _elements(_tree(UED)))
    assert sum(len(e.attrib) for e in _elements(_tree(tree_edit(UED, 7, "drop-attribute")))) \
        == attrs - 1


def test_the_values_come_from_the_edge_cases_and_the_document():
    values = set()
    for seed in range(200):
        root = _tree(tree_edit(UED, seed, "set-attribute"))
        values |= {v for e in _elements(root) for v in e.attrib.values()}
    assert {"1e309", "nan", "-1", "2147483648"} & values
    original = {v for e in _elements(_tree(UED)) for v in e.attrib.values()}
    assert values - original  # new values, not only the document's own


def test_a_seed_repeats_its_mutation():
    assert [tree_edit(UED, s) for s in range(20)] == [tree_edit(UED, s) for s in range(20)]
    assert len({tree_edit(UED, s) for s in range(20)}) > 10


def test_the_byte_mutator_takes_what_the_tree_edits_cannot():
    flipped = []

    def byte_mutator(data: bytes, max_size: int) -> bytes:
        flipped.append(data)
        return data[::-1][:max_size]

    assert mutate_xml(b"\x00 not xml <", 100, 3, byte_mutator) == b"< lmx ton \x00"
    assert mutate_xml(UED, 10_000, 5, byte_mutator) == UED[::-1]  # one call in five
    assert mutate_xml(UED, 40, 3, byte_mutator) == UED[::-1][:40]  # the edit would not fit
    assert len(flipped) == 3
    assert _tree(mutate_xml(UED, 10_000, 3, _never)) is not None


def test_crossover_grafts_a_subtree_of_the_other_input():
    other = b'<q><graft marker="yes"><leaf/></graft></q>'
    grafted = [crossover_xml(UED, other, 100_000, s) for s in range(10)]
    assert all(_tree(g).tag == _tree(UED).tag for g in grafted)
    assert any(b'marker="yes"' in g for g in grafted)
    assert crossover_xml(b"not xml", other, 100, 1) == b"not xml"
    assert crossover_xml(UED, other, 10, 1) == UED[:10]


def test_the_xml_targets_fuzz_with_the_tree_mutator():
    xml = {n for n, t in TARGETS.items() if t.structure == "xml"}
    assert {"didl", "gbsdtobin", "ued", "aqos", "ucd"} <= xml
    pytest.importorskip("atheris", reason="atheris (the test extra) is not installed")
    proc = subprocess.run([sys.executable, "-m", "fuzz", "ued", "--runs", "300", "--seed", "1",
                           "--shallow", "--seconds", "60"], cwd=ROOT, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "mutator xml" in proc.stderr
    assert re.search(r"MS: \d+ .*Custom", proc.stderr), proc.stderr[-3000:]
