"""Active learning in the TUI: the instruction order by model confidence (`lpmtool annotate --order
uncertainty`, the O key), and the one confidence definition the benchmark shares."""

from __future__ import annotations

import math
from types import SimpleNamespace

import pytest
from annotate_support import app_kwargs, make_corpus, scenes

from lpmtool.annotate import create_app
from lpmtool.annotate_core import open_session
from lpmtool.annotate_core.session import GoldSuggester
from lpmtool.annotate_core.suggest import ModelSuggester, confidence
from lpmtool.cli import main
from lpmtool.errors import BadInput

SIZE = (120, 36)
#: per-node log-probability of the fake model's best assignment, by instruction text (confidence e^-k)
K = {"pick up the blue cube": 0.1, "pick up the leftmost red gear": 2.0,
     "put the green ball in the white cup": 1.0, "pick up the crackers box": 0.5,
     "pick up the ball on your left": 3.0}
#: the fixture's instructions least confident first (fx01-01 and fx02-03 have the same text: corpus order)
UNCERTAINTY_ORDER = ["fx02-02", "fx01-02", "fx01-03", "fx02-01", "fx01-01", "fx02-03"]


class FakeLPM:
    def infer(self, phrases):
        nodes = {a: [] for a in phrases.addresses()}
        return SimpleNamespace(nodes=nodes, score=-K[phrases.text] * len(nodes))


@pytest.fixture
def corpus(tmp_path):
    return make_corpus(tmp_path)


def _suggesters():
    return [GoldSuggester(), ModelSuggester(FakeLPM())]


def test_confidence_is_the_geometric_mean_per_node():
    assert confidence(-3.0, 3) == pytest.approx(math.exp(-1.0))
    assert confidence(0.5, 4) == 1.0 and confidence(-2.0, 0) == pytest.approx(math.exp(-2.0))


def test_uncertainty_order_and_next_unreviewed_follow_the_confidence(corpus):
    s, _ = open_session(corpus, "alice", scene_objects=scenes(corpus).scene_objects, suggesters=_suggesters())
    try:
        ids = [i.id for i in s.instructions]
        order = s.ordered(range(len(s)), "uncertainty")
        assert [ids[n] for n in order] == UNCERTAINTY_ORDER
        assert s.ordered([3, 1], "corpus") == [3, 1]
        s.mark_reviewed("fx01-03")
        after = ids.index("fx01-02")
        assert ids[s.next_unreviewed(after, order)] == "fx02-01"  # fx01-03 is reviewed: skipped
        assert ids[s.next_unreviewed(after)] == "fx02-01"  # corpus order: the next one after it
        assert ids[s.next_unreviewed(ids.index("fx02-03"), order)] == "fx02-02"  # round to the start
        with pytest.raises(BadInput, match="unknown instruction order 'sideways'"):
            s.ordered([0], "sideways")
    finally:
        s.log.release()


def test_without_a_model_uncertainty_order_is_corpus_order(corpus):
    s, _ = open_session(corpus, "alice", scene_objects=scenes(corpus).scene_objects)
    try:
        assert s.ordered(range(len(s)), "uncertainty") == list(range(len(s)))
    finally:
        s.log.release()


@pytest.mark.asyncio
async def test_the_app_opens_at_the_least_confident_and_O_switches_the_order(corpus):
    app = create_app(corpus, "alice", **app_kwargs(corpus), suggesters=_suggesters(), order="uncertainty")
    async with app.run_test(size=SIZE) as pilot:
        await app.workers.wait_for_complete()
        await pilot.pause()
        ids = [i.id for i in app.session.instructions]
        assert [ids[n] for n in app.rows] == UNCERTAINTY_ORDER
        assert app.iid == "fx02-02"  # a new annotator starts at the least confident instruction
        assert "order: least confident first" in str(app.query_one("#filter-label").render())
        await pilot.press("n")
        assert app.iid == "fx01-02"
        await pilot.press("r", "u")  # reviewed; the next unreviewed in this order
        assert app.iid == "fx01-03"
        await pilot.press("O")  # corpus order: the same instruction stays shown
        assert [ids[n] for n in app.rows] == ids and app.iid == "fx01-03"
        await pilot.press("n")
        assert app.iid == "fx02-01"
        await pilot.press("f10")  # the alias: back to uncertainty order
        assert [ids[n] for n in app.rows] == UNCERTAINTY_ORDER and app.iid == "fx02-01"
        await pilot.press("q")
    assert app.return_code == 0

    # reopened: the resume point wins over "start at the least confident"
    app = create_app(corpus, "alice", **app_kwargs(corpus), suggesters=_suggesters(), order="uncertainty")
    async with app.run_test(size=SIZE) as pilot:
        await app.workers.wait_for_complete()
        await pilot.pause()
        assert app.iid == "fx02-01" and [ids[n] for n in app.rows] == UNCERTAINTY_ORDER
        await pilot.press("q")


def test_an_unknown_order_is_one_line_and_exit_2(corpus, capsys):
    assert main(["annotate", str(corpus), "--annotator", "alice", "--order", "sideways"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--order 'sideways': use one of corpus, uncertainty" in err


@pytest.mark.asyncio
async def test_the_filter_key_while_confidences_are_computed_moves_on_from_the_one_asked_for(corpus):
    import time

    class SlowLPM(FakeLPM):
        def infer(self, phrases):
            time.sleep(0.1)
            return super().infer(phrases)

    app = create_app(corpus, "alice", **app_kwargs(corpus), suggesters=[GoldSuggester(), ModelSuggester(SlowLPM())])
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("f", "f", "f", "f")  # ... -> low confidence: computed in a thread
        assert app.filter_id == "lowconf"
        await pilot.press("f")  # meanwhile: on to "all", not to "low confidence" again
        assert app.filter_id == "all"
        await app.workers.wait_for_complete()
        await pilot.pause()
        assert app.filter_id == "all" and len(app.rows) == 6  # the late result does not bring the old filter back
        await pilot.press("q")
