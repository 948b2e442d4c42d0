"""Hand-built world models and hand-written Γ^S / Γ^P annotations for the DCG and model tests.

The annotation style follows corpus/GUIDE.md's shape: an NP grounds to the objects it refers to, a PP to its
relation and object, a VP to its planning constraint, S to its VP's constraints.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from lpmtool.language import Phrase, parse_phrases
from lpmtool.world_model import PerceivedObject, WorldModel

NOUN = {"cube": "cuboid", "block": "cuboid", "ball": "sphere", "gear": "cylinder"}
COLOR_OF_NP = ("red", "green", "blue", "yellow")


def world(objs: list[tuple[str, str, float, float, float]], scene: str = "t") -> WorldModel:
    """Objects (color, geometry, x, y, size_edge) -> a complete world model."""
    out = []
    for i, (color, geom, x, y, e) in enumerate(objs):
        region = "left" if y > 0.15 else "right" if y < -0.15 else "center"
        pos = np.array([x, y, e / 2])
        out.append(PerceivedObject(id=f"c{i + 1}", properties={
            "color": color, "geometry": geom, "label": "other", "region": region, "position": pos,
            "aabb": (pos - e / 2, pos + e / 2)}))
    return WorldModel(scene_id=scene, objects=out, configuration=["complete"])


def random_world(rng: np.random.Generator, n: int) -> WorldModel:
    objs = []
    for _ in range(n):
        objs.append((str(rng.choice(COLOR_OF_NP)), str(rng.choice(["cuboid", "sphere", "cylinder"]))
                     , float(rng.uniform(-0.3, 0.3)), float(rng.uniform(-0.45, 0.45)), float(rng.uniform(0.03, 0.08))))
    return world(objs)


def referents(wm: WorldModel, color: str | None, geom: str | None, sup: str | None) -> list[str]:
    ms = [o for o in wm.objects if (color is None or o.get("color") == color)
          and (geom is None or o.get("geometry") == geom)]
    if sup == "leftmost":
        ms = [max(ms, key=lambda o: o.get("position")[1])] if ms else []
    elif sup == "rightmost":
        ms = [min(ms, key=lambda o: o.get("position")[1])] if ms else []
    return [o.id for o in ms]


def np_text(color: str | None, noun: str, sup: str | None) -> str:
    return " ".join(w for w in ("the", sup, color, noun) if w)


def annotate_task(phrases: Phrase, refs: dict[str, list[str]]) -> dict[str, list[str]]:
    """Γ^S nodes: NPs from `refs` (by text), VPs pick/place over their children's objects."""
    nodes: dict[str, list[str]] = {}
    for p in phrases.bottom_up():
        kids = [nodes[c.address] for c in p.children]
        if p.type == "NP":
            nodes[p.address] = [f"object:{i}" for i in refs.get(p.text, [])]
        elif p.type == "PP":
            rel = p.words[0][0]
            nodes[p.address] = [f"relation:{rel}"] + kids[0]
        elif p.type == "VP" and p.words and p.words[0][0] == "pick":
            objs = [s.split(":")[1] for s in kids[-1] if s.startswith("object:")]
            nodes[p.address] = [f"constraint:pick({o})" for o in objs]
        elif p.type == "VP" and p.words and p.words[0][0] == "put":
            a = [s.split(":")[1] for s in kids[0] if s.startswith("object:")]
            rel = kids[1][0].split(":")[1]
            b = [s.split(":")[1] for s in kids[1] if s.startswith("object:")]
            nodes[p.address] = [f"constraint:place({x},{rel},{y})" for x in a for y in b]
        elif p.type in ("S", "VP"):
            nodes[p.address] = sorted({s for k in kids for s in k if s.startswith("constraint:")})
        else:
            nodes[p.address] = []
    return nodes


def sg_examples(seed: int, count: int, n_objects: int = 8) -> list[tuple[Phrase, WorldModel, dict]]:
    """Random unambiguous pick / place instructions over random world models."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < count:
        wm = random_world(rng, n_objects)
        o = wm.objects[int(rng.integers(len(wm.objects)))]
        noun = {"cuboid": "cube", "sphere": "ball", "cylinder": "gear"}[o.get("geometry")]
        color = o.get("color")
        sup = None
        if len(referents(wm, color, o.get("geometry"), None)) > 1:
            sup = "leftmost" if rng.random() < 0.5 else "rightmost"
            if referents(wm, color, o.get("geometry"), sup) != [o.id]:
                continue
        text = "pick up " + np_text(color, noun, sup)
        refs = {np_text(color, noun, sup): [o.id]}
        if rng.random() < 0.4:
            others = [x for x in wm.objects if x.id != o.id
                      and len(referents(wm, x.get("color"), x.get("geometry"), None)) == 1]
            if others:
                t = others[0]
                tn = {"cuboid": "cube", "sphere": "ball", "cylinder": "gear"}[t.get("geometry")]
                tt = np_text(t.get("color"), tn, None)
                if tt != np_text(color, noun, sup):
                    text = f"put {np_text(color, noun, sup)} near {tt}"
                    refs[tt] = [t.id]
        phrases = parse_phrases(text)
        out.append((phrases, wm, annotate_task(phrases, refs)))
    return out


LPM_NPS = {
    "the blue cube": ["cd:blue", "gd:cuboid|cd:blue"],
    "the red cube": ["cd:red", "gd:cuboid|cd:red"],
    "the green ball": ["cd:green", "gd:sphere|cd:green"],
    "the red ball": ["cd:red", "gd:sphere|cd:red"],
    "the crackers box": ["ld:crackers_box"],
    "the chips can": ["ld:chips_can"],
    "the leftmost blue gear": ["cd:blue", "gd:cylinder|cd:blue", "pd:3dof|gd:cylinder"],
    "the blue ball": ["cd:blue", "gd:sphere|cd:blue"],
    "the green cube": ["cd:green", "gd:cuboid|cd:green"],
}
LPM_TEXTS = ("pick up the blue cube", "pick up the red ball", "pick up the crackers box", "pick up the green ball",
             "put the red cube near the chips can", "pick up the leftmost blue gear",
             "put the blue ball near the crackers box", "pick up the green cube")


def lpm_instruction(text: str) -> SimpleNamespace:
    """An `Instruction`-like record with Γ^P nodes: NPs from LPM_NPS, parents the union of their children."""
    ph = parse_phrases(text)
    nodes: dict[str, list[str]] = {}
    for p in ph.bottom_up():
        if p.type == "NP":
            nodes[p.address] = list(LPM_NPS.get(p.text, []))
        else:
            seen: list[str] = []
            for c in p.children:
                seen += [s for s in nodes[c.address] if s not in seen]
            nodes[p.address] = seen
    return SimpleNamespace(id=text, text=text, phrases=ph, perceptual=nodes)
