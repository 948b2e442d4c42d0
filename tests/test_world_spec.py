"""Scene specs: the committed scenes, round trips, the generator, and one-line errors for bad specs."""

from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import pytest

from lpmtool.errors import BadInput
from lpmtool.paths import scenes_dir
from lpmtool.world import generate_spec, list_scenes, load_spec, parse_spec
from lpmtool.world.catalogue import catalogue
from lpmtool.world.generate import composition, table_for

SCHEMA = json.loads((scenes_dir() / "schema.json").read_text())


def test_ten_scenes_cover_the_papers_complexities():
    ids = list_scenes()
    assert ids == [f"scene{i:02d}" for i in range(1, 11)]
    complexities = {load_spec(s).complexity for s in ids}
    assert {15, 16, 17, 18, 20} <= complexities <= set(range(15, 21))


@pytest.mark.parametrize("scene", [f"scene{i:02d}" for i in range(1, 11)])
def test_committed_scene_is_canonical_and_obeys_the_schema(scene):
    path = scenes_dir() / f"{scene}.json"
    raw = json.loads(path.read_text())
    jsonschema.validate(raw, SCHEMA)
    spec = load_spec(scene)
    assert spec.to_json() == path.read_text()  # round trip: parse then write gives the file back
    assert parse_spec(json.loads(spec.to_json())) == spec
    assert not any(o.occluded for o in spec.objects)
    gears = {o.color for o in spec.objects if o.kind == "gear"}
    cups = {o.color for o in spec.objects if o.kind == "cup"}
    assert not gears & cups


def test_committed_scenes_hold_distractors_that_need_spatial_words():
    for scene in list_scenes():
        spec = load_spec(scene)
        pairs = [(o.kind, o.color) for o in spec.objects if not o.kind_entry.is_ycb]
        assert len(pairs) > len(set(pairs)), f"{scene}: no two objects of the same kind and colour"


def test_schema_kinds_match_the_catalogue():
    kinds = SCHEMA["properties"]["objects"]["items"]["properties"]["kind"]["enum"]
    assert kinds == list(catalogue().kinds)


def _base() -> dict:
    return {"id": "t", "table": {"size": [0.7, 1.0]}, "objects": [
        {"id": "o1", "kind": "gear", "color": "blue", "position": [0.0, 0.0]},
        {"id": "o2", "kind": "crackers_box", "position": [0.1, 0.3], "yaw": 0.5},
    ]}


def test_ycb_colour_defaults_to_the_catalogue():
    spec = parse_spec(_base())
    assert spec.objects[1].color == "red"


@pytest.mark.parametrize(("edit", "message"), [
    (lambda d: d["objects"][0].update(kind="gearz"), "x.json: objects[0].kind: unknown kind 'gearz'; did you mean 'gear'?"),
    (lambda d: d["objects"][0].update(scale=-1), "x.json: objects[0].scale: must be positive, got -1.0"),
    (lambda d: d["objects"][0].update(scale=3), "x.json: objects[0].scale: 3.0 is outside 0.86..1.14 for kind 'gear'"),
    (lambda d: d["objects"][0].update(position=[0.0, 0.49]), "x.json: objects[0].position: o1 (gear) at (0.0, 0.49) is off the table"),
    (lambda d: d["objects"][0].update(position=[0.1, 0.3]), "x.json: objects[1].position: o2 overlaps o1"),
    (lambda d: d["objects"][0].update(color="purple"), "x.json: objects[0].color: unknown colour 'purple'"),
    (lambda d: d["objects"][1].update(color="blue"), "x.json: objects[1].color: a crackers_box is red, not blue"),
    (lambda d: d["objects"][0].pop("color"), "x.json: objects[0]: missing field 'color'"),
    (lambda d: d["objects"][1].update(id="o1"), "x.json: objects[1].id: duplicate id 'o1'"),
    (lambda d: d["table"].update(size=[0.7, -1]), "x.json: table.size: sizes must be in (0, 10] metres"),
    (lambda d: d["objects"].append({"id": "o3", "kind": "cup", "color": "blue", "position": [-0.2, -0.3]}),
     "x.json: objects: a gear and a cup of the same colour (blue)"),
    (lambda d: d.update(colour="red"), "x.json: colour: unknown field"),
])
def test_bad_specs_are_one_line_errors_naming_file_and_field(edit, message):
    raw = _base()
    edit(raw)
    with pytest.raises(BadInput) as err:
        parse_spec(raw, "x.json")
    assert str(err.value).startswith(message)
    assert "\n" not in str(err.value)


def test_bad_file_and_unknown_scene(tmp_path: Path):
    bad = tmp_path / "broken.json"
    bad.write_text("{not json")
    with pytest.raises(BadInput, match="broken.json: not JSON"):
        load_spec(bad)
    with pytest.raises(BadInput, match=r"unknown scene 'scene99'.*known: scene01\.\.scene10"):
        load_spec("scene99")


def test_generator_is_deterministic_and_valid_for_any_size():
    a = generate_spec(12, seed=5, check_visibility=False)
    b = generate_spec(12, seed=5, check_visibility=False)
    assert a.to_json() == b.to_json()
    assert generate_spec(12, seed=6, check_visibility=False).to_json() != a.to_json()
    big = generate_spec(100, seed=1, check_visibility=False)
    assert big.complexity == 100 and big.table_size == table_for(100)
    assert big.table_size[0] > 0.7  # a larger table for larger scenes
    from lpmtool.world.generate import MAX_OBJECTS, MIN_OBJECTS

    assert (MIN_OBJECTS, MAX_OBJECTS) == (5, 400)  # past 100 the camera's frame grows with the table
    for n in (MIN_OBJECTS - 1, MAX_OBJECTS + 1):
        with pytest.raises(BadInput, match=f"not {n}"):
            generate_spec(n, seed=0)


def test_composition_never_pairs_a_gear_and_a_cup_of_one_colour():
    import numpy as np

    for seed in range(40):
        objects = composition(20, np.random.default_rng(seed))
        gears = {c for k, c in objects if k == "gear"}
        cups = {c for k, c in objects if k == "cup"}
        assert not gears & cups
