"""The capture studio: a tiny capture made by the CLI, read back by the loader; camera
conventions checked by projecting the simulated garment into the masks."""
import json
import shutil
import subprocess
import sys

import numpy as np
import pytest

import drape
from drape.dataset import load_capture


def drape_cli(*args, timeout=600):
    return subprocess.run([sys.executable, "-m", "drape", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout)


def _grow(mask, pixels):
    out = mask.copy()
    for _ in range(pixels):
        grown = out.copy()
        grown[1:] |= out[:-1]
        grown[:-1] |= out[1:]
        grown[:, 1:] |= out[:, :-1]
        grown[:, :-1] |= out[:, 1:]
        out = grown
    return out


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("capture") / "tiny"
    r = drape_cli("capture", "--preset", "tiny", "--motion", "spin_stop", "--out", out)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    return load_capture(out)


def test_the_tiny_capture_has_every_view_and_frame(tiny):
    assert tiny.frames == 76 and len(tiny.cameras) == 5
    assert tiny.frontal.name == "frontal"
    for cam in tiny.cameras:
        for frame in (0, tiny.frames - 1):
            image, mask = tiny.image(cam, frame), tiny.mask(cam, frame)
            assert image.shape == (128, 128, 3) and mask.shape == (128, 128)
            assert 0.01 < mask.mean() < 0.5, f"{cam.name} frame {frame}: the character fills {mask.mean():.0%}"
            assert image[~_grow(mask, 2)].max() == 0, "the background should be black"
    assert tiny.motion.frames == tiny.frames and tiny.joint_positions.shape[:2] == (76, len(tiny.joint_names))


def test_the_garment_projects_into_the_masks(tiny):
    """Cameras are OpenCV convention over Drape's Y-up world: project the simulated skirt."""
    for cam in tiny.cameras:
        for frame in (0, 40, 75):
            uv, depth = cam.project(tiny.garment_vertices[frame])
            assert (depth > 0).all()
            px = np.floor(uv).astype(int)
            inside = (px[:, 0] >= 0) & (px[:, 0] < cam.width) & (px[:, 1] >= 0) & (px[:, 1] < cam.height)
            assert inside.all()
            mask = tiny.mask(cam, frame)
            # The skirt is one layer of cloth: at 128 pixels its rim covers under half a pixel
            # in places, so allow misses, but only right beside the silhouette.
            hits = mask[px[:, 1], px[:, 0]].mean()
            assert hits > 0.75, f"{cam.name} frame {frame}: {hits:.0%} of the skirt lands on the mask"
            assert _grow(mask, 3)[px[:, 1], px[:, 0]].all(), f"{cam.name} frame {frame}: skirt off the silhouette"


def test_the_cameras_are_framed_to_the_performance(tiny):
    """Each camera's focal length is chosen so the whole performance just fits: the character
    fills most of the frontal view's height, and no view cuts it off."""
    framing = tiny.meta["framing"]
    assert framing["mode"] == "auto" and framing["margin"] == 0.08
    assert 1.6 < framing["character_height"] < 1.9
    focal_mm = [cam.K[0, 0] / cam.width * 36.0 for cam in tiny.cameras]
    assert framing["focal_mm"][0] == pytest.approx(min(focal_mm), abs=1e-3)
    assert framing["focal_mm"][1] == pytest.approx(max(focal_mm), abs=1e-3)
    assert min(focal_mm) > 40, "zoomed in from the old fixed 24 mm"
    spans = []
    for frame in range(0, tiny.frames, 5):
        rows = np.flatnonzero(tiny.mask(tiny.frontal, frame).any(axis=1))
        spans.append((rows[-1] - rows[0] + 1) / tiny.frontal.height)
    assert max(spans) > 0.8, f"the character spans at most {max(spans):.0%} of the frontal view's height"
    for cam in tiny.cameras:
        for frame in (0, 40, 75):
            mask = tiny.mask(cam, frame)
            edge = np.concatenate([mask[:2].ravel(), mask[-2:].ravel(), mask[:, :2].ravel(), mask[:, -2:].ravel()])
            assert not edge.any(), f"{cam.name} frame {frame}: the character touches the image's edge"
        # Aimed at the performance's centre from the ring (radius 3.5 m, height 1.1 m).
        centre = -cam.world_to_camera[:3, :3].T @ cam.world_to_camera[:3, 3]
        assert np.hypot(centre[0], centre[2]) == pytest.approx(3.5, abs=1e-4)
        assert centre[1] == pytest.approx(1.1, abs=1e-4)
        uv, _ = cam.project(np.array([framing["centre"]]))
        np.testing.assert_allclose(uv[0], [cam.width / 2, cam.height / 2], atol=0.05)


def test_the_images_show_colours_and_a_pattern(tiny):
    """Not plain grey: body parts in several colours with a fine checker, the skirt red and cream."""
    image, mask = tiny.image(tiny.frontal, 40).astype(int), tiny.mask(tiny.frontal, 40)
    inner = mask & ~_grow(~mask, 1)  # away from the silhouette's anti-aliased rim
    rgb = image[inner]
    assert len(rgb) > 500
    saturation = rgb.max(axis=1) - rgb.min(axis=1)
    assert np.median(saturation) > 25, "the character looks grey"
    # Several distinct colours: coarse colour bins that each hold over 2% of the pixels.
    bins = np.unique(rgb // 64 @ [16, 4, 1], return_counts=True)[1]
    assert (bins > 0.02 * len(rgb)).sum() >= 5, f"only {(bins > 0.02 * len(rgb)).sum()} distinct colours"
    red = (rgb[:, 0] > 1.5 * rgb[:, 1] + 20) & (rgb[:, 0] > 1.5 * rgb[:, 2] + 20)
    assert 0.05 < red.mean() < 0.6, f"the skirt's red squares cover {red.mean():.0%} of the character"
    # A fine pattern: neighbouring pixels inside the character differ often and by a lot.
    both = inner[:, 1:] & inner[:, :-1]
    step = np.abs(image[:, 1:] - image[:, :-1]).sum(axis=-1)[both]
    assert (step > 60).mean() > 0.1, f"local contrast: {(step > 60).mean():.0%} of neighbouring pixels differ"


def test_the_skirt_swings_with_the_spin_and_keeps_its_waistband(tiny):
    v = tiny.garment_vertices
    pelvis = tiny.joint_positions[:, tiny.joint_names.index("hips")]
    pinned = np.load(tiny.path / "garment.npz")["pinned"]
    hem = v[:, -len(pinned):]
    radius = np.hypot(hem[..., 0] - pelvis[:, None, 0], hem[..., 2] - pelvis[:, None, 2]).mean(axis=1)
    standing, spinning = radius[25:30].mean(), radius[50:76].max()
    assert spinning > standing * 1.15, f"hem radius {standing:.3f} m standing, {spinning:.3f} m spinning"
    # The waistband follows the pelvis rigidly.
    band = v[:, pinned]
    assert np.abs(np.linalg.norm(band - pelvis[:, None], axis=-1).std(axis=0)).max() < 1e-3


def test_same_settings_same_data(tmp_path):
    outs = []
    for k in range(2):
        out = tmp_path / f"run{k}"
        r = drape_cli("capture", "--preset", "tiny", "--cameras", "1", "--resolution", "32", "--seconds", "0.2",
                      "--out", out)
        assert r.returncode == 0, r.stderr[-2000:]
        outs.append(out)
    for rel in ("images/frontal/000005.png", "masks/ring00/000006.png", "cameras.json"):
        assert (outs[0] / rel).read_bytes() == (outs[1] / rel).read_bytes(), rel
    a, b = np.load(outs[0] / "garment.npz"), np.load(outs[1] / "garment.npz")
    np.testing.assert_array_equal(a["vertices"], b["vertices"])


def test_bad_captures_are_named(tiny, tmp_path):
    broken = tmp_path / "broken"
    shutil.copytree(tiny.path, broken)
    (broken / "meta.json").unlink()
    with pytest.raises(drape.DrapeError, match="incomplete capture"):
        load_capture(broken)
    shutil.copy(tiny.path / "meta.json", broken / "meta.json")
    cams = json.loads((broken / "cameras.json").read_text())
    cams["cameras"][1]["K"] = [[1, 0], [0, 1]]
    (broken / "cameras.json").write_text(json.dumps(cams))
    with pytest.raises(drape.DrapeError, match="3x3 K"):
        load_capture(broken)
    shutil.copy(tiny.path / "cameras.json", broken / "cameras.json")
    (broken / "images" / "frontal" / "000003.png").write_bytes(b"not a png")
    with pytest.raises(drape.DrapeError, match="000003.png"):
        load_capture(broken).image("frontal", 3)
    r = drape_cli("capture", "--preset", "tiny", "--out", tiny.path)
    assert r.returncode == 1 and "never written over" in r.stderr
    r = drape_cli("capture", "--preset", "huge", "--out", tmp_path / "x")
    assert r.returncode == 1 and "unknown capture preset" in r.stderr


def test_held_out_cameras_are_flagged_and_checked(tiny, tmp_path):
    assert tiny.held_out_cameras == [] and tiny.training_cameras == tiny.cameras
    assert all(c["held_out"] is False for c in json.loads((tiny.path / "cameras.json").read_text())["cameras"])
    copy = tmp_path / "copy"
    shutil.copytree(tiny.path, copy, ignore=shutil.ignore_patterns("images", "masks"))
    cams = json.loads((copy / "cameras.json").read_text())
    cams["cameras"][2]["held_out"] = True
    del cams["cameras"][3]["held_out"]  # optional, false when absent
    (copy / "cameras.json").write_text(json.dumps(cams))
    c = load_capture(copy)
    assert [cam.name for cam in c.held_out_cameras] == ["ring01"] and c.camera("ring01").held_out
    assert [cam.name for cam in c.training_cameras] == ["frontal", "ring00", "ring02", "ring03"]
    assert c.frontal in c.training_cameras and not c.camera("ring02").held_out
    for bad, message in (("yes", "'held_out' must be true or false"), (1, "'held_out' must be true or false"),
                         (None, "'held_out' must be true or false")):
        cams["cameras"][2]["held_out"] = bad
        (copy / "cameras.json").write_text(json.dumps(cams))
        with pytest.raises(drape.DrapeError, match=message):
            load_capture(copy)
    cams["cameras"][2]["held_out"] = False
    cams["cameras"][0]["held_out"] = True
    (copy / "cameras.json").write_text(json.dumps(cams))
    with pytest.raises(drape.DrapeError, match="frontal camera cannot be held out"):
        load_capture(copy)


def test_the_avatar_preset_holds_out_four_cameras_at_both_heights():
    from drape.studio.presets import PRESETS, settings
    avatar = settings("avatar")
    assert (avatar.cameras, avatar.ring_height, avatar.ring_height_alt, avatar.held_out) == (16, 1.1, 1.8, 4)
    held = avatar.held_out_cameras()
    assert held == [2, 5, 10, 13]  # 56, 124, 236 and 304 degrees from the frontal camera
    assert sorted(k % 2 for k in held) == [0, 0, 1, 1]  # two low, two high
    for name, preset in PRESETS.items():
        if name != "avatar":
            assert preset.held_out == 0 and preset.held_out_cameras() == [], name
    assert PRESETS["tiny"].cameras == 4 and PRESETS["tiny"].resolution == 128 and PRESETS["tiny"].samples == 4
    with pytest.raises(drape.DrapeError, match="at most half"):
        settings("avatar", cameras=6)


def test_any_rig_and_any_clip(tmp_path):
    from conftest import MOCAP, RIGS
    witch = next(r for r in RIGS if "witch" in r.name)
    out = tmp_path / "witch"
    r = drape_cli("capture", "--preset", "tiny", "--cameras", "2", "--resolution", "64", "--seconds", "0.5",
                  "--character", witch, "--motion", MOCAP[1], "--out", out)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    c = load_capture(out)
    assert c.meta["character_kind"] == "rig" and "Hips" in c.joint_names
    for cam in c.cameras:
        uv, depth = cam.project(c.garment_vertices[-1])
        px = np.floor(uv).astype(int)
        assert (depth > 0).all() and _grow(c.mask(cam, c.frames - 1), 3)[px[:, 1], px[:, 0]].all()
