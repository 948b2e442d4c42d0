"""Perception scored on clutter piles (`lpmtool.evaluation.clutter`), as benchmarks/clutter.py and `lpmtool eval`
report it."""

from __future__ import annotations

import json

from lpmtool.commands.experiments import _clutter_piles
from lpmtool.evaluation.clutter import markdown


def test_one_pile_is_scored_per_pile_and_in_total(tmp_path):
    (tmp_path / "summary.md").write_text("# Summary\n")
    out, written = _clutter_piles(tmp_path, 1, repeats=0, execution=False, table_limit=1)  # pile90000, once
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
    assert {p.name for p in written} == {"clutter.md", "clutter.json", "summary.md", "pile_tables.md",
                                         "pile_tables.json"}
    tables = json.loads((tmp_path / "pile_tables.json").read_text())
    assert tables["instructions"] == 1 and tables["piles"] == ["pile90000"]
    assert out["tables"]["summary"] == tables["summary"]
    assert "Table 3: grounding accuracy" in (tmp_path / "summary.md").read_text()


def test_the_pile_tables_summarise_both_modes_side_by_side():
    from lpmtool.experiments.pile_tables import markdown, summarise

    def row(right_a, right_c, t2, t4, lpm):
        mode = {"right": right_a, "why": "", "chain_cpu_s": t2, "perception_s": t2, "sg_s": 0.01, "objects": 3}
        return {"id": "x", "scene": "pile90000", "text": "pick up the cup", "status": "grounded", "lpm_right": lpm,
                "adaptive": mode, "complete": {**mode, "right": right_c, "perception_s": t4, "chain_cpu_s": t4,
                                               "objects": 20}}

    rows = [row(True, True, 0.1, 0.4, True), row(False, True, 0.2, 0.4, False), row(True, False, 0.3, 0.3, True)]
    s = summarise(rows)
    assert s["lpm_accuracy"] == 2 / 3
    assert s["adaptive"]["sg_accuracy"] == 2 / 3 and s["complete"]["sg_accuracy"] == 2 / 3
    assert s["adaptive"]["perception_s"] == 0.2 and s["complete"]["perception_s"] == 0.4
    assert s["perception_ratio"] == 0.5  # median of 0.25, 0.5, 1.0
    assert s["complete"]["objects"] == 20
    text = markdown({"piles": ["pile90000"], "instructions": 3, "rows": rows, "summary": s})
    assert "| Table 2: perception, median ms (T2 / T4, wall) | 200.0 | 400.0 |" in text
    assert "root configuration exactly right on 66.7%" in text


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

