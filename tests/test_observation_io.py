"""Observation folders (rgb.png, 16-bit depth.png, camera.json): round trip, estimated frame, every bad input."""

from __future__ import annotations

import json
import shutil

import cv2
import numpy as np
import pytest

from lpmtool import world
from lpmtool.cli import main
from lpmtool.errors import BadInput
from lpmtool.observation import Observation
from lpmtool.observation_io import load_observation, read_observation, save_observation

#: perception without the label MLP and the 6-DOF registration: the stages that the depth decides
NO_LEARNING = ["cd:red", "cd:green", "cd:blue", "cd:white", "cd:yellow", "cd:orange", "gd:sphere", "gd:cylinder",
               "gd:cuboid", "rd:left", "rd:right", "rd:center", "bd:non_oriented", "bd:oriented", "pd:3dof"]


@pytest.fixture(scope="module")
def scene01():
    return world.get_observation("scene01")


@pytest.fixture(scope="module")
def folder(tmp_path_factory, scene01):
    return save_observation(scene01, tmp_path_factory.mktemp("obs") / "scene01", scene="scene01")


def _copy(folder, tmp_path):
    out = tmp_path / "frame"
    shutil.copytree(folder, out)
    return out


def _same_world_model(a, b, position_tol: float, min_overlap: float = 0.99) -> None:
    assert [o.id for o in a.objects] == [o.id for o in b.objects]
    for x, y in zip(a.objects, b.objects, strict=True):
        for key in ("color", "geometry", "region"):
            assert x.get(key) == y.get(key), (x.id, key)
        assert np.abs(np.asarray(x.get("position")) - np.asarray(y.get("position"))).max() <= position_tol, x.id
        for corner_a, corner_b in zip(x.get("aabb"), y.get("aabb"), strict=True):
            assert np.abs(np.asarray(corner_a) - np.asarray(corner_b)).max() <= position_tol, x.id
        overlap = len(np.intersect1d(x.pixels, y.pixels)) / len(np.union1d(x.pixels, y.pixels))
        assert overlap >= min_overlap, x.id


def test_files_are_what_sensors_write(folder):
    depth = cv2.imread(str(folder / "depth.png"), cv2.IMREAD_UNCHANGED)
    rgb = cv2.imread(str(folder / "rgb.png"), cv2.IMREAD_UNCHANGED)
    meta = json.loads((folder / "camera.json").read_text())
    assert depth.dtype == np.uint16 and depth.ndim == 2 and rgb.dtype == np.uint8 and rgb.shape[2] == 3
    assert {"width", "height", "fx", "fy", "cx", "cy", "depth_scale", "camera_to_robot"} <= set(meta)
    assert meta["scene"] == "scene01" and np.asarray(meta["camera_to_robot"]).shape == (4, 4)


def test_round_trip_equals_the_render_up_to_quantization(folder, scene01):
    from lpmtool.perception import Pipeline

    loaded, scene, note = load_observation(str(folder))
    assert scene == "scene01" and note is None
    assert np.array_equal(loaded.rgb, scene01.rgb)
    diff = np.abs(loaded.depth.astype(np.float64) - scene01.depth)
    assert np.nanmax(diff) <= 0.0002 / 2 + 1e-6  # half the 0.2 mm unit
    assert np.allclose(loaded.camera.extrinsics, scene01.camera.extrinsics, atol=1e-9)
    # perception snaps depth to the 0.2 mm unit the render was saved in: the same world model, pixel for pixel
    pipeline = Pipeline()
    a, b = pipeline.perceive(scene01, "complete"), pipeline.perceive(loaded, "complete")
    _same_world_model(a, b, 1e-9, min_overlap=1.0)
    assert [o.get("label") for o in a.objects] == [o.get("label") for o in b.objects]


def test_without_camera_to_robot_the_frame_is_estimated_and_said(tmp_path, scene01):
    from lpmtool.perception import Pipeline

    folder = save_observation(scene01, tmp_path / "frame", with_transform=False)
    loaded, scene, note = load_observation(str(folder))
    assert scene is None and "estimated from the depth" in note
    # the simulator's robot frame has the table top at z = 0 and its centre at the origin: recovered to ~cm
    assert np.allclose(loaded.camera.position, scene01.camera.position, atol=0.01)
    assert np.allclose(loaded.camera.extrinsics[:3, :3], scene01.camera.extrinsics[:3, :3], atol=0.01)
    pipeline = Pipeline()
    _same_world_model(pipeline.perceive(scene01, NO_LEARNING), pipeline.perceive(loaded, NO_LEARNING), 0.01)


def _eight_bit_depth(d):
    cv2.imwrite(str(d / "depth.png"), np.full((480, 640), 100, np.uint8))


def _small_depth(d):
    cv2.imwrite(str(d / "depth.png"), np.full((240, 320), 5000, np.uint16))


def _zero_depth(d):
    cv2.imwrite(str(d / "depth.png"), np.zeros((480, 640), np.uint16))


def _wall_depth(d):  # a wall facing the camera: no horizontal plane
    cv2.imwrite(str(d / "depth.png"), np.full((480, 640), 5000, np.uint16))


def _no_camera(d):
    (d / "camera.json").unlink()


def _edit_camera(**changes):
    def edit(d):
        meta = json.loads((d / "camera.json").read_text())
        for k, v in changes.items():
            if v is None:
                meta.pop(k)
            else:
                meta[k] = v
        (d / "camera.json").write_text(json.dumps(meta))
    return edit


def _broken_json(d):
    (d / "camera.json").write_text("{\"width\": 640,")


def _scatter_no_transform(d):  # no plane at all (a wall would pass: it is a table seen from above)
    rng = np.random.default_rng(0)
    cv2.imwrite(str(d / "depth.png"), rng.integers(2500, 15000, (480, 640)).astype(np.uint16))
    _edit_camera(camera_to_robot=None)(d)


@pytest.mark.parametrize("damage, file, message", [
    (_eight_bit_depth, "depth.png", "is 8-bit"),
    (_small_depth, "depth.png", "is 320×240 but rgb.png is 640×480"),
    (_zero_depth, "depth.png", "every pixel is 0"),
    (_wall_depth, "depth.png", "no table in view"),
    (_scatter_no_transform, "depth.png", "no table in view"),
    (_no_camera, "camera.json", "missing"),
    (_edit_camera(fx=None, cy=None), "camera.json", "incomplete, missing fx, cy"),
    (_edit_camera(depth_scale=0), "camera.json", "depth_scale must be positive"),
    (_edit_camera(width=320), "camera.json", "says 320×480"),
    (_edit_camera(camera_to_robot=[[1, 0, 0]]), "camera.json", "4×4"),
    (_broken_json, "camera.json", "not valid JSON"),
])
def test_bad_folders_exit_2_naming_the_file(folder, tmp_path, capsys, damage, file, message):
    frame = _copy(folder, tmp_path)
    damage(frame)
    assert main(["perceive", str(frame), "--complete"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(frame / file) in err and message in err, err


def test_nan_depth_is_bad_input(scene01):
    from lpmtool.perception import Pipeline

    blank = Observation("blank", scene01.rgb, np.full_like(scene01.depth, np.nan), scene01.camera)
    with pytest.raises(BadInput, match="no valid"):
        Pipeline().perceive(blank, ["cd:red"])


def test_a_failed_write_leaves_nothing(tmp_path, scene01, monkeypatch):
    import os

    from lpmtool import atomic

    calls = []
    real_fsync = os.fsync

    def full_disk_on_the_second_file(fd):
        calls.append(fd)
        if len(calls) == 2:  # rgb.png is on disk, depth.png fails
            raise OSError(28, "No space left on device")
        return real_fsync(fd)

    monkeypatch.setattr(atomic.os, "fsync", full_disk_on_the_second_file)
    with pytest.raises(OSError):
        save_observation(scene01, tmp_path / "frame")
    assert list(tmp_path.iterdir()) == []


def test_render_save_writes_a_folder_that_perceive_reads(tmp_path, capsys):
    out = tmp_path / "s01"
    assert main(["scenes", "render", "scene01", "--save", str(out), "--noise", "kinect", "--seed", "3"]) == 0
    observation, info = read_observation(out)
    assert info.noise == {"model": "kinect", "seed": 3} and info.depth_scale == 0.001
    capsys.readouterr()
    assert main(["perceive", str(out), "--symbols", "cd:green", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["objects"] and "kinect" in result["note"]


def test_render_save_rejects_a_bad_noise_before_writing(tmp_path, capsys):
    assert main(["scenes", "render", "scene01", "--save", str(tmp_path / "x"), "--noise", "kinnect"]) == 2
    assert "did you mean 'kinect'" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
