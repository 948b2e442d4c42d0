"""Small corpora in h2sl's XML format, written for the tests (h2sl's own corpus is GPL-2 and never committed).

`write_corpus` lays out a few worlds of blocks on a table with instructions whose gold grounding sets follow
h2sl's annotation conventions (a phrase's set holds the container and its objects, an NP of a relation word holds
the spatial relation)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

ORDINALS = {1: "first", 2: "second", 3: "third"}
NUMERALS = {2: "two", 3: "three", 4: "four"}
_OBJ = ('    <object id="{id}" object_type="{type}" object_color="na" position="{x},{y},{z}" '
        'orientation="0,0,0,1" linear_velocity="0,0,0" angular_velocity="0,0,0"/>')


def world_objects(rng: np.random.Generator, n_blocks: int) -> list[tuple[str, str, float, float]]:
    out = [("hand-left", "robot", 0.3, 0.9), ("hand-right", "robot", 0.3, -0.9), ("table", "table", 1.0, 0.0)]
    ys = np.sort(rng.uniform(-0.5, 0.5, n_blocks))
    for i, y in enumerate(ys):
        out.append((f"w{rng.integers(1 << 30)}b{i}", "block", float(1.0 + rng.uniform(-0.02, 0.02)), float(y)))
    return out


def _set(items: list[str]) -> str:
    return "<grounding_set>" + "".join(items) + "</grounding_set>"


def _words(words: list[tuple[str, str]], start: int) -> str:
    return "".join(f'<{t} text="{w}" order="{start + i}"/>' for i, (w, t) in enumerate(words))


def _container(ctype: str, ids: list[str]) -> list[str]:
    return [f'<container container_type="{ctype}" object_ids="{",".join(ids)}"/>'] + [f'<object id="{i}"/>' for i in ids]


def examples_for(objects: list[tuple[str, str, float, float]]) -> list[tuple[str, str]]:
    """(instruction, phrase XML) pairs for one world."""
    blocks = sorted([o for o in objects if o[1] == "block"], key=lambda o: -o[3])  # leftmost (largest y) first
    left = [b[0] for b in blocks]
    out = []
    for k in (1, 2, 3):
        ids = left[k - 1]
        text = f"the {ORDINALS[k]} block from the left"
        xml = ("<NP>" + _set([f'<object id="{ids}"/>'])
               + "<NP>" + _set([f'<object_property object_type="block" spatial_relation_type="na" index="{k}"/>',
                                f'<index value="{k}"/>', '<object_type object_type="block"/>'])
               + _words([("the", "DT"), (ORDINALS[k], "JJ"), ("block", "NN")], 0) + "</NP>"
               + "<PP>" + _set(['<spatial_relation spatial_relation_type="left"/>']) + _words([("from", "IN")], 3)
               + "<NP>" + _set(['<spatial_relation spatial_relation_type="left"/>'])
               + _words([("the", "DT"), ("left", "NN")], 4) + "</NP></PP></NP>")
        out.append((text, xml))
    for n in (2, 3):
        ids = left[-n:]  # the n rightmost
        text = f"{NUMERALS[n]} blocks on the right"
        xml = ("<NP>" + _set(_container("group", ids))
               + "<NP>" + _set([f'<abstract_container object_type="block" number="{n}" index="1" object_color="na"/>',
                                f'<number value="{n}"/>', '<object_type object_type="block"/>'])
               + _words([(NUMERALS[n], "CD"), ("blocks", "NNS")], 0) + "</NP>"
               + "<PP>" + _set(['<spatial_relation spatial_relation_type="right"/>']) + _words([("on", "IN")], 2)
               + "<NP>" + _set(['<spatial_relation spatial_relation_type="right"/>'])
               + _words([("the", "DT"), ("right", "NN")], 3) + "</NP></PP></NP>")
        out.append((text, xml))
    xml = ("<NP>" + _set(_container("row", left)) + "<NP>" + _set(['<container_type container_type="row"/>'])
           + _words([("the", "DT"), ("row", "NN")], 0) + "</NP>"
           + "<PP>" + _set(_container("group", left)) + _words([("of", "IN")], 2)
           + "<NP>" + _set(_container("group", left)) + _words([("blocks", "NNS")], 3) + "</NP></PP></NP>")
    out.append(("the row of blocks", xml))
    return out


def write_corpus(directory: Path, n_worlds: int = 4, seed: int = 0) -> list[Path]:
    rng = np.random.default_rng(seed)
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    for _ in range(n_worlds):
        objects = world_objects(rng, int(rng.integers(4, 6)))
        world = "\n".join(_OBJ.format(id=i, type=t, x=x, y=y, z=0.74) for i, t, x, y in objects)
        for text, tree in examples_for(objects):
            path = directory / f"example_{len(paths) + 1:04d}.xml"
            path.write_text(f'<?xml version="1.0" encoding="UTF-8"?>\n<root>\n  <instruction text="{text}"/>\n'
                            f'  <world time="0">\n{world}\n  </world>\n  {tree}\n</root>\n')
            paths.append(path)
    return paths
