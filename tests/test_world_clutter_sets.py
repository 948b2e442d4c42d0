"""The clutter piles at scale: disjoint training and benchmark seed ranges, the committed benchmark piles and
`lpmtool scenes generate --clutter --count N --seed S --out DIR`."""

from __future__ import annotations

import json

import numpy as np
import pytest

from lpmtool import world
from lpmtool.cli import main
from lpmtool.errors import BadInput
from lpmtool.world.clutter_sets import (
    BENCH_SEEDS,
    PILE_MAX,
    PILE_MIN,
    TRAIN_COUNT,
    TRAIN_SEEDS,
    bench_ids,
    pile_seeds,
    pile_set,
    pile_size,
)
from lpmtool.world.generate import CLUTTER_COMPLEXITIES, CLUTTER_SEED


def test_the_training_and_benchmark_ranges_are_disjoint_and_miss_the_demo_piles():
    assert not set(TRAIN_SEEDS) & set(BENCH_SEEDS)
    assert len(BENCH_SEEDS) >= 30 and TRAIN_COUNT <= len(TRAIN_SEEDS)
    demo = [CLUTTER_SEED * 100 + i for i in range(1, len(CLUTTER_COMPLEXITIES) + 1)]
    assert {pile_set(s) for s in demo} == {"other"}
    assert pile_set(TRAIN_SEEDS[-1]) == "train" and pile_set(BENCH_SEEDS[0]) == "bench"


def test_pile_sizes_are_fixed_by_the_seed_and_span_10_to_25():
    sizes = [pile_size(s) for s in TRAIN_SEEDS]
    assert sizes == [pile_size(s) for s in TRAIN_SEEDS]
    assert min(sizes) == PILE_MIN and max(sizes) == PILE_MAX


def test_a_seed_range_may_not_straddle_training_and_benchmark():
    with pytest.raises(BadInput, match="straddle"):
        pile_seeds(5, BENCH_SEEDS[0] - 2)
    with pytest.raises(BadInput, match="at least 1"):
        pile_seeds(0, TRAIN_SEEDS[0])
    assert list(pile_seeds(3, TRAIN_SEEDS[0])) == list(TRAIN_SEEDS[:3])


def test_the_benchmark_piles_are_committed_lying_and_leaning():
    assert [i for i in world.list_clutter_scenes() if i.startswith("pile")] == bench_ids()
    tilted = total = 0
    for seed, pid in zip(BENCH_SEEDS, bench_ids(), strict=True):
        spec = world.load_spec(pid)
        assert spec.seed == seed and len(spec.objects) == pile_size(seed)
        for o in spec.objects:
            x, y, _, _ = o.orientation
            tilted += np.degrees(np.arccos(np.clip(abs(1 - 2 * (x * x + y * y)), -1, 1))) > 20
            total += 1
    assert total >= 30 * PILE_MIN and tilted > total / 2  # most objects lie or lean


def test_the_unknown_scene_error_and_the_listing_name_the_clutter_scenes(capsys):
    assert main(["scenes", "show", "pile1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "clutter01..clutter05" in err and "pile90000..pile90029" in err
    assert main(["scenes", "list", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [s["id"] for s in out["scenes"]] == world.list_scenes()
    assert [s["id"] for s in out["clutter"]] == world.list_clutter_scenes()


def test_count_needs_clutter_and_a_seed_range_within_one_set(capsys):
    assert main(["scenes", "generate", "--count", "2"]) == 2
    assert "--count goes with --clutter" in capsys.readouterr().err
    assert main(["scenes", "generate", "--clutter", "--count", "3", "--seed", "89999"]) == 2
    assert "straddle" in capsys.readouterr().err


def test_generate_count_writes_piles_named_by_seed(tmp_path, capsys):
    seed = 10010  # a 10-object training pile: the smallest, to keep the test short
    assert pile_size(seed) == PILE_MIN
    assert main(["scenes", "generate", "--clutter", "--count", "1", "--seed", str(seed), "--out",
                 str(tmp_path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [s["id"] for s in out["scenes"]] == ["pile10010"] and out["scenes"][0]["complexity"] == 10
    spec = world.load_spec(tmp_path / "pile10010.json")
    assert all(o.orientation is not None for o in spec.objects)
