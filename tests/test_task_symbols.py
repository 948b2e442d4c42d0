"""Task symbols: renaming the object ids a symbol names is one method, `TaskSymbol.renamed`."""

from __future__ import annotations

import pytest

from lpmtool.symbols import parse_task_symbol

IDS = {"c1": "o3", "c2": "o1"}


@pytest.mark.parametrize("symbol, expected", [
    ("constraint:pick(c1)", "constraint:pick(o3)"),
    ("constraint:place(c1,near,c2)", "constraint:place(o3,near,o1)"),
    ("constraint:place(c2,in,region:center)", "constraint:place(o1,in,region:center)"),  # the region stays
    ("object:c2", "object:o1"),
    ("color:red", "color:red"),
    ("relation:near", "relation:near"),
])
def test_renamed_replaces_exactly_the_object_ids(symbol, expected):
    assert parse_task_symbol(symbol).renamed(IDS.get).name == expected


def test_renamed_gives_none_when_an_id_has_no_new_name():
    assert parse_task_symbol("constraint:place(c1,on,c9)").renamed(IDS.get) is None
    assert parse_task_symbol("object:c9").renamed(IDS.get) is None
    assert parse_task_symbol("constraint:pick(c9)").renamed(lambda o: IDS.get(o, "?")).name == "constraint:pick(?)"


def test_the_front_ends_rename_through_it():
    from lpmtool.experiments.exp3_grounding import rename_objects
    from lpmtool.experiments.exp4_task_success import objects_of, to_true

    assert to_true("constraint:place(c1,in,region:left)", IDS) == "constraint:place(o3,in,region:left)"
    assert to_true("constraint:place(c1,near,c7)", IDS) == "constraint:place(o3,near,?)"
    assert objects_of(["constraint:place(c1,in,region:left)", "constraint:pick(c2)"]) == {"c1", "c2"}
    assert rename_objects("constraint:place(c1,in,region:left)", IDS) == "constraint:place(o3,in,region:left)"
