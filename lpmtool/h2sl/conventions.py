"""h2sl's annotation conventions as constraints on every phrase's assignments (the engine's
``constrain_assignments`` hook, `lpmtool.dcg.domain`). Each holds without exception over the corpus's 1,595
phrases; the DCG decides each candidate on its own given the children, so its best assignment can break them.

- *One container for several blocks*: a phrase that grounds to two or more blocks also grounds to exactly one
  container, the one of exactly those blocks (449 of 449 phrases); a phrase of one block or none grounds to no
  container of blocks (1,146 of 1,146). Unconstrained, the DCG keeps the blocks and drops their container (a
  plural in a world never trained on), keeps two containers of different types over them, or keeps a
  container and all but one of its blocks.
- *Number agreement* (`head_number`): a phrase whose head noun is a singular count noun ("the second block",
  "[the leftmost block] [of the row]") grounds to one block or none (none of the 1,029 such phrases to
  more); one whose head is a plural ("blocks") or a collective noun ("row", "group") to none or several, never
  to one block (none of 561).
- *The partitive domain* (`partitive_domain`): when a prepositional child names a set of blocks ("the leftmost
  block [of the row]", "two blocks [in the group] on the right"), the phrase's blocks are in that set (167 of
  167 phrases).

Under the constraints the blocks and the containers of blocks are decided jointly, as one of the options "no
block", "one block", "a container and exactly its blocks" (those the head noun's number and the partitive
domain admit); every other candidate stays independent. The k best assignments under the constraints are
exact: the k best joint options (each scored by its log-odds sum) combined with the k best assignments of the
independent candidates (`k_best_assignments_batch`).
"""

from __future__ import annotations

import heapq
from collections.abc import Callable

import numpy as np

from lpmtool.dcg.search import k_best_assignments_batch
from lpmtool.dcg.space import SymbolSpace
from lpmtool.language import Phrase


def joint_tables(kinds: np.ndarray, members: list[tuple[int, ...]], blocks: frozenset[int]) -> dict:
    """What the constraint reads of a space: the rows of the block objects, of the containers of blocks, and
    which blocks each container holds (a (containers, blocks) 0/1 matrix, and per container row the rows of its
    blocks)."""
    row_of = {members[i][0]: i for i in np.flatnonzero(kinds == "object").tolist() if members[i][0] in blocks}
    block_rows = np.array(sorted(row_of.values()), dtype=np.int64)
    position = {members[r][0]: j for j, r in enumerate(block_rows.tolist())}
    container_rows = [i for i in np.flatnonzero(kinds == "container").tolist()
                      if members[i] and blocks.issuperset(members[i])]
    holds = np.zeros((len(container_rows), block_rows.size))
    sizes = [len(members[r]) for r in container_rows]
    holds[np.repeat(np.arange(len(container_rows)), sizes),
          [position[m] for r in container_rows for m in members[r]]] = 1.0
    rest = np.ones(len(kinds), dtype=bool)
    rest[block_rows] = False
    rest[container_rows] = False
    return {"block_rows": block_rows, "container_rows": np.array(container_rows, dtype=np.int64), "holds": holds,
            "joint_rows": np.concatenate([block_rows, np.array(container_rows, dtype=np.int64)]),
            "rest_rows": np.flatnonzero(rest), "block_position": {r: j for j, r in enumerate(block_rows.tolist())},
            "container_blocks": {r: frozenset(row_of[m] for m in members[r]) for r in container_rows}}


def _joint_options(tables: dict, z: np.ndarray, k: int, number: str | None = None,
                   within: np.ndarray | None = None) -> list[tuple[float, tuple[int, ...]]]:
    """The k best options for the blocks and the containers of blocks, as (log-odds sum, rows): none, one
    block, or a container with exactly its blocks (ties: in that order, then by row); `number` ``one`` leaves
    out the containers, ``many`` the single blocks (`head_number`); `within` (per block) leaves out every option
    holding a block outside it (`partitive_domain`)."""
    blocks, containers, holds = tables["block_rows"], tables["container_rows"], tables["holds"]
    zb = z[blocks]
    values = np.concatenate([[0.0], zb, z[containers] + holds @ zb])
    if number == "one":
        values[1 + blocks.size:] = -np.inf
    elif number == "many":
        values[1:1 + blocks.size] = -np.inf
    if within is not None:  # (a block outside the partitive domain: no option holds it)
        values[1:1 + blocks.size][~within] = -np.inf
        values[1 + blocks.size:][(holds[:, ~within] > 0).any(axis=1)] = -np.inf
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


def constrained_k_best(tables: dict, z: np.ndarray, k: int, number: str | None = None,
                       within: np.ndarray | None = None, rest_best: list | None = None
                       ) -> list[tuple[float, tuple[int, ...]]]:
    """The k most probable assignments (log-probability, expressed rows sorted) of independent binary variables
    with log-odds `z`, among those that keep the container convention (and the head noun's `number`, and the
    partitive domain `within`). `rest_best`: the k best assignments of the other candidates (`rest_rows`
    positions), if the caller has them."""
    rest = tables["rest_rows"]
    # log P = Σ_j log σ(−z_j) + Σ_{j expressed} z_j: the joint part's base plus its option's log-odds sum
    joint_base = float(-np.logaddexp(0.0, z[tables["joint_rows"]]).sum())
    options = _joint_options(tables, z, k, number, within)
    if rest_best is None:
        rest_best = k_best_assignments_batch(z[rest][None], k)[0]
    pairs = [(rs + joint_base + js, tuple(sorted(rest[list(re)].tolist() + list(je))))
             for rs, re in rest_best for js, je in options]
    return heapq.nsmallest(k, pairs, key=lambda p: (-p[0], p[1]))


def head_number(phrase: Phrase, collective: Callable[[str], bool]) -> str | None:
    """The grammatical number of the phrase's head noun: its last noun, or for a phrase without one the head
    of its first noun-phrase child ("[the leftmost block] [of the row]"). ``one`` for a singular count noun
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


def partitive_domain(space: SymbolSpace, children: list[tuple[Phrase, np.ndarray]]) -> np.ndarray | None:
    """Per block (`joint_tables` order), is it in a container of blocks a prepositional child expressed ("the
    leftmost block [of the row]")? None when no such child expressed one. What a phrase picks out of a set its preposition names is in that set (167 of 167
    such phrases of the corpus)."""
    tables = space.extra["joint"]
    containers = set(tables["container_rows"].tolist())
    rows = [i for child, idx in children if child.type == "PP" for i in idx.tolist() if i in containers]
    if not rows:
        return None
    members = {m for r in rows for m in space.extra["members"][r]}
    return np.array([space.extra["members"][b][0] in members for b in tables["block_rows"].tolist()])


def admissible(tables: dict, expressed: tuple[int, ...], number: str | None = None,
               within: np.ndarray | None = None) -> bool:
    """Does the assignment keep the conventions (the container, the head noun's `number`, the domain `within`)?"""
    position, holds = tables["block_position"], tables["container_blocks"]
    blocks = [i for i in expressed if i in position]
    containers = [i for i in expressed if i in holds]
    if len(blocks) < 2:
        if containers or (number == "many" and blocks):
            return False
    elif number == "one" or len(containers) != 1 or holds[containers[0]] != frozenset(blocks):
        return False
    return within is None or all(within[position[b]] for b in blocks)


def constrained(space: SymbolSpace, log_odds: np.ndarray, best: list[list[tuple[float, tuple[int, ...]]]],
                number: str | None = None, within: list[np.ndarray | None] | None = None
                ) -> list[list[tuple[float, tuple[int, ...]]]]:
    """The engine's k best assignments per child combination (`best[d]`, under the log-odds `log_odds[d]`)
    replaced by the k best that keep the convention, agree with the head noun's `number` and stay within each
    combination's partitive domain (`within[d]`). A combination whose k best all keep them keeps them as they
    are: they are the k best admissible ones too."""
    tables = space.extra["joint"]
    if tables["block_rows"].size < 2:
        return best
    within = within or [None] * len(best)
    redo = [d for d, b in enumerate(best) if not all(admissible(tables, e, number, within[d]) for _, e in b)]
    if not redo:
        return best
    z = np.asarray(log_odds, dtype=float)[redo]
    rest = k_best_assignments_batch(np.ascontiguousarray(z[:, tables["rest_rows"]]), max(len(b) for b in best))
    out = list(best)
    for j, d in enumerate(redo):
        out[d] = constrained_k_best(tables, z[j], len(best[d]), number, within[d], rest[j])
    return out
