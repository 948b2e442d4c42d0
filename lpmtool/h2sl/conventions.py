"""h2sl's container convention as a constraint on every phrase's assignments (the engine's
``constrain_assignments`` hook, `lpmtool.dcg.domain`).

The annotation of h2sl's corpus never breaks this rule: a phrase that grounds to two or more blocks also grounds
to exactly one container, the one of exactly those blocks (449 of 449 phrases), and a phrase of one block or
none grounds to no container of blocks (1,146 of 1,146). The DCG decides each candidate on its own given the
children, so its best assignment can keep the blocks and drop their container (a plural in a world never
trained on), keep two containers of different types over them, or keep a container and all but one of its
blocks. Under the constraint the blocks and the containers of blocks are decided jointly: one of the options
"no block", "one block", "a container and exactly its blocks"; every other candidate stays independent. The
k best assignments under the constraint are exact: the k best joint options (each scored by its log-odds sum)
combined with the k best assignments of the independent candidates (`k_best_assignments`).
"""

from __future__ import annotations

import heapq
from collections.abc import Callable

import numpy as np

from lpmtool.dcg.search import k_best_assignments
from lpmtool.dcg.space import SymbolSpace
from lpmtool.language import Phrase


def joint_tables(kinds: np.ndarray, members: list[tuple[int, ...]], blocks: frozenset[int]) -> dict:
    """What the constraint reads of a space: the rows of the block objects, of the containers of blocks, and
    which blocks each container holds (a (containers, blocks) 0/1 matrix)."""
    block_rows = np.array([i for i, k in enumerate(kinds) if k == "object" and members[i][0] in blocks],
                          dtype=np.int64)
    position = {members[r][0]: j for j, r in enumerate(block_rows.tolist())}
    container_rows = np.array([i for i, k in enumerate(kinds) if k == "container" and members[i]
                               and all(m in blocks for m in members[i])], dtype=np.int64)
    holds = np.zeros((container_rows.size, block_rows.size))
    for j, r in enumerate(container_rows.tolist()):
        holds[j, [position[m] for m in members[r]]] = 1.0
    rest = np.ones(len(kinds), dtype=bool)
    rest[block_rows] = False
    rest[container_rows] = False
    return {"block_rows": block_rows, "container_rows": container_rows, "holds": holds,
            "rest_rows": np.flatnonzero(rest)}


def _joint_options(tables: dict, z: np.ndarray, k: int, number: str | None = None
                   ) -> list[tuple[float, tuple[int, ...]]]:
    """The k best options for the blocks and the containers of blocks, as (log-odds sum, rows): none, one
    block, or a container with exactly its blocks (ties: in that order, then by row); `number` ``one`` leaves
    out the containers, ``many`` the single blocks (`head_number`)."""
    blocks, containers, holds = tables["block_rows"], tables["container_rows"], tables["holds"]
    zb = z[blocks]
    values = np.concatenate([[0.0], zb, z[containers] + holds @ zb])
    if number == "one":
        values[1 + blocks.size:] = -np.inf
    elif number == "many":
        values[1:1 + blocks.size] = -np.inf
    order = np.argsort(-values, kind="stable")[:k]
    out = []
    for o in order.tolist():
        if values[o] == -np.inf:
            break
        if o == 0:
            rows: tuple[int, ...] = ()
        elif o <= blocks.size:
            rows = (int(blocks[o - 1]),)
        else:
            c = o - 1 - blocks.size
            rows = (int(containers[c]), *blocks[holds[c] > 0].tolist())
        out.append((float(values[o]), rows))
    return out


def constrained_k_best(tables: dict, z: np.ndarray, k: int, number: str | None = None
                       ) -> list[tuple[float, tuple[int, ...]]]:
    """The k most probable assignments (log-probability, expressed rows sorted) of independent binary variables
    with log-odds `z`, among those that keep the container convention (and the head noun's `number`)."""
    joint = np.concatenate([tables["block_rows"], tables["container_rows"]])
    rest = tables["rest_rows"]
    # log P = Σ_j log σ(−z_j) + Σ_{j expressed} z_j: the joint part's base plus its option's log-odds sum
    joint_base = float(-np.logaddexp(0.0, z[joint]).sum())
    options = _joint_options(tables, z, k, number)
    rest_best = [(s, tuple(rest[list(e)].tolist())) for s, e in k_best_assignments(z[rest], k)]
    pairs = [(rs + joint_base + js, tuple(sorted(re + je))) for rs, re in rest_best for js, je in options]
    return heapq.nsmallest(k, pairs, key=lambda p: (-p[0], p[1]))


def head_number(phrase: Phrase, collective: Callable[[str], bool]) -> str | None:
    """The grammatical number of the phrase's head noun: its last noun, or for a phrase without one the head
    of its first noun-phrase child ("[the farthest block] [in the row]"). ``one`` for a singular count noun
    ("block"), ``many`` for a plural ("blocks") or a collective noun ("row", "group": `collective`), None
    without a noun."""
    nouns = [(w, t) for w, t in phrase.words if t.startswith("NN")]
    if nouns:
        word, tag = nouns[-1]
        return "many" if tag in ("NNS", "NNPS") or collective(word.lower()) else "one"
    for child in phrase.children:
        if child.type == "NP":
            found = head_number(child, collective)
            if found is not None:
                return found
    return None


def constrained(space: SymbolSpace, log_odds: np.ndarray, best: list[tuple[float, tuple[int, ...]]],
                number: str | None = None) -> list[tuple[float, tuple[int, ...]]]:
    """The engine's k best assignments `best` replaced by the k best that keep the convention and agree with
    the head noun's `number`."""
    tables = space.extra["joint"]
    if tables["block_rows"].size < 2:
        return best
    return constrained_k_best(tables, np.asarray(log_odds, dtype=float), len(best), number)
