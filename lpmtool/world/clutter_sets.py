"""The clutter piles at scale: one seed range for training, a disjoint one for the benchmark (issue 25).

A pile is `generate_clutter_spec(pile_size(seed), seed)`: 10 to 25 objects dropped in random orientations onto
two or three heaps and settled by PyBullet (lying, leaning, touching, resting on each other). Its id is
``pile<seed>``. The seed alone fixes the pile, so a range of seeds is a data set:

- `TRAIN_SEEDS` (10000..10999): for training (the label network's clutter crops). `TRAIN_COUNT` piles from
  its start are the documented training set (docs/WORLD.md says why that many);
- `BENCH_SEEDS` (90000..90029): the 30 benchmark piles, committed as ``scenes/piles/pile900NN.json`` and scored
  by ``benchmarks/clutter.py``; nothing may train on them;
- the five demonstration piles ``clutter01..clutter05`` (seeds 424201..424205) are in neither range.

``lpmtool scenes generate --clutter --count N --seed S --out DIR`` writes the piles of seeds S..S+N-1.
"""

from __future__ import annotations

import numpy as np

from lpmtool.errors import BadInput

TRAIN_SEEDS = range(10_000, 11_000)
BENCH_SEEDS = range(90_000, 90_030)
#: Piles of the training set: the first `TRAIN_COUNT` seeds of `TRAIN_SEEDS` (about 1,050 object crops).
TRAIN_COUNT = 60
PILE_MIN, PILE_MAX = 10, 25
PILE_PREFIX = "pile"
PILES_SUBDIR = "piles"  # scenes/piles/: the committed benchmark piles

assert not set(TRAIN_SEEDS) & set(BENCH_SEEDS)


def pile_size(seed: int) -> int:
    """The number of objects (10..25) of the pile of `seed`: uniform, from its own random stream."""
    return int(np.random.default_rng([seed, 25]).integers(PILE_MIN, PILE_MAX + 1))


def pile_id(seed: int) -> str:
    return f"{PILE_PREFIX}{seed}"


def pile_set(seed: int) -> str:
    """Which set the pile of `seed` belongs to: ``train``, ``bench`` or ``other``."""
    if seed in TRAIN_SEEDS:
        return "train"
    if seed in BENCH_SEEDS:
        return "bench"
    return "other"


def pile_seeds(count: int, first_seed: int) -> range:
    """Seeds first_seed..first_seed+count-1, checked: a count of at least 1 and a range within one set (or
    outside both), so that a training run can never take a benchmark pile by accident."""
    if count < 1:
        raise BadInput(f"--count must be at least 1, got {count}")
    if first_seed < 0:
        raise BadInput(f"--seed must be non-negative, got {first_seed}")
    seeds = range(first_seed, first_seed + count)
    if len({pile_set(s) for s in seeds}) > 1:
        raise BadInput(f"seeds {seeds[0]}..{seeds[-1]} straddle the training ({TRAIN_SEEDS[0]}..{TRAIN_SEEDS[-1]}) "
                       f"and benchmark ({BENCH_SEEDS[0]}..{BENCH_SEEDS[-1]}) ranges: keep to one")
    return seeds


def generate_pile(seed: int):
    """The pile of `seed` (a `SceneSpec` with id ``pile<seed>``)."""
    from lpmtool.world.generate import generate_clutter_spec

    return generate_clutter_spec(pile_size(seed), seed, scene_id=pile_id(seed))


def bench_ids() -> list[str]:
    """Ids of the 30 benchmark piles, in seed order."""
    return [pile_id(s) for s in BENCH_SEEDS]


def train_ids(count: int = TRAIN_COUNT) -> list[str]:
    return [pile_id(s) for s in TRAIN_SEEDS[:count]]
