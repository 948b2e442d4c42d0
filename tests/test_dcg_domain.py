"""The DCG's seam with its models is explicit: every optional hook the engine reads is declared (with its
default) in `lpmtool.dcg.domain`, and read only through `hook_of`; the inference memo is an object the DCG owns,
never saved with it."""

from __future__ import annotations

import ast
from pathlib import Path

from dcg_fixtures import sg_examples

from lpmtool.dcg.domain import OPTIONAL_HOOKS, Domain, InferenceMemo, hook_of

DCG_DIR = Path(__file__).resolve().parents[1] / "lpmtool" / "dcg"


def _calls(name: str) -> list[tuple[str, ast.Call]]:
    out = []
    for path in DCG_DIR.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == name:
                out.append((path.name, node))
    return out


def _reads_domain(call: ast.Call) -> bool:
    first = call.args[0] if call.args else None
    return isinstance(first, ast.Attribute) and first.attr == "domain"


def test_the_engine_probes_no_undeclared_hook():
    probes = [f"{file}:{c.lineno}" for fn in ("getattr", "hasattr") for file, c in _calls(fn) if _reads_domain(c)]
    assert probes == [], "read domain hooks through hook_of, declared in lpmtool/dcg/domain.py"
    used = {c.args[1].value for _, c in _calls("hook_of")}
    assert used == set(OPTIONAL_HOOKS), "declared and used hooks differ"
    for name in OPTIONAL_HOOKS:
        assert f"``{name}" in Domain.__doc__, f"{name} is not described in Domain's docstring"


def test_hook_of_gives_the_domains_own_or_the_declared_default():
    class Plain:
        static_cacheable = True

    assert hook_of(Plain(), "static_cacheable") is True and hook_of(Plain(), "engine_lexical") is True
    assert hook_of(Plain(), "passes_through") is None
    try:
        hook_of(Plain(), "no_such_hook")
    except KeyError:
        pass
    else:
        raise AssertionError("an undeclared hook must be refused")


def test_the_memo_is_owned_by_the_model_and_never_saved(tmp_path):
    from lpmtool.models.sg import SymbolGroundingModel

    train = sg_examples(seed=0, count=12)
    sg = SymbolGroundingModel().fit(train)
    dcg = sg.dcg_
    assert isinstance(dcg.memo, InferenceMemo) and dcg.memo is dcg.memo
    phrases, world_model, _ = train[0]
    before = sg.ground(phrases, world_model).constraints
    assert dcg.memo.phrase_tokens  # inference filled it
    assert "_memo" not in dcg.__getstate__()
    loaded = SymbolGroundingModel.load(sg.save(tmp_path / "sg.npz"))
    assert "_memo" not in loaded.dcg_.__dict__  # nothing of it in the file: made on first use
    assert loaded.ground(phrases, world_model).constraints == before
    assert loaded.dcg_.memo.phrase_tokens
