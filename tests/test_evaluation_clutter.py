"""Perception scored on clutter piles (`lpmtool.evaluation.clutter`), as benchmarks/clutter.py and `lpmtool eval`
report it."""

from __future__ import annotations

import json

from lpmtool.commands.experiments import _clutter_piles
from lpmtool.evaluation.clutter import markdown


def test_one_pile_is_scored_per_pile_and_in_total(tmp_path):
    (tmp_path / "summary.md").write_text("# Summary\n")
    out, written = _clutter_piles(tmp_path, 1, repeats=0)  # pile90000, perceived once
    pile, total = out["piles"][0], out["summary"]
    assert pile["scene"] == "pile90000" and total["piles"] == 1
    for key in ("visible", "found", "merged", "split", "spurious", "candidates"):
        assert pile[key] == total[key]
    assert 0 < total["found"] <= total["visible"] == 23  # the pile's 23 objects are all visible
    assert total["bop"]["n"] == total["visible"] and 0 < total["bop"]["ar"] <= 1
    assert set(total["segmentation_ms"]) == {"without_separation", "with_separation"}
    assert f"| found | {total['found']}/23 " in markdown(out)
    assert "## Clutter piles" in (tmp_path / "summary.md").read_text()
    assert json.loads((tmp_path / "clutter.json").read_text())["summary"]["found"] == total["found"]
    assert {p.name for p in written} == {"clutter.md", "clutter.json", "summary.md"}


def test_separation_finds_more_objects_of_a_pile_than_depth_alone():
    """Issue 25.2 on a benchmark pile: pile90001 (10 objects) loses objects to merges without the separation."""
    from lpmtool import world
    from lpmtool.evaluation.matching import score_segmentation
    from lpmtool.perception.segmentation import segment
    from lpmtool.world_model import PerceivedObject, WorldModel

    obs, gt = world.get_observation("pile90001"), world.get_ground_truth("pile90001")
    found = {}
    for sep in (0, 1):
        seg = segment(obs, {"separate": sep})
        wm = WorldModel(scene_id="pile90001", configuration=[],
                        objects=[PerceivedObject(c.id, pixels=c.pixels) for c in seg.candidates])
        found[sep] = score_segmentation(wm, gt).found
    assert found[1] > found[0]

