"""glTF animations of the shared rigs, sampled by the core, against a plain NumPy evaluation of
the same file's node hierarchy (the oracle), and the motion library's medleys made from them."""
import json
import struct

import numpy as np
import pytest

import drape
from drape import _core, motion_library
from drape.motion import read_rig_animations

from conftest import SHARED

MANNEQUINY = SHARED / "rigs" / "mannequiny-0.3.0.glb"
CESIUM = SHARED / "rigs" / "cesium_man.glb"
needs_rigs = pytest.mark.skipif(not (MANNEQUINY.exists() and CESIUM.exists()), reason="../shared/data/rigs is missing")


def _glb(path):
    data = path.read_bytes()
    n = struct.unpack("<I", data[12:16])[0]
    doc = json.loads(data[20:20 + n])
    return doc, data[20 + n + 8:]


def _accessor(doc, binary, index):
    a = doc["accessors"][index]
    view = doc["bufferViews"][a["bufferView"]]
    width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}[a["type"]]
    assert a["componentType"] == 5126 and view.get("byteStride", 4 * width) == 4 * width
    start = view.get("byteOffset", 0) + a.get("byteOffset", 0)
    return np.frombuffer(binary, np.float32, a["count"] * width, start).reshape(a["count"], width).astype(np.float64)


def _quat_matrix(q):  # x, y, z, w
    x, y, z, w = q / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _slerp(a, b, u):
    if np.dot(a, b) < 0:
        b = -b
    angle = np.arccos(np.clip(np.dot(a, b), -1, 1))
    if angle < 1e-9:
        return a
    return (np.sin((1 - u) * angle) * a + np.sin(u * angle) * b) / np.sin(angle)


def oracle_positions(path, animation, t, doc=None):
    """World position of every node at time t, from the file's LINEAR or STEP channels."""
    doc, binary = (_glb(path)[0] if doc is None else doc), _glb(path)[1]
    nodes = doc["nodes"]
    trs = [{"t": np.array(n.get("translation", [0, 0, 0]), float), "r": np.array(n.get("rotation", [0, 0, 0, 1]), float),
            "s": np.array(n.get("scale", [1, 1, 1]), float)} for n in nodes]
    anim = next(a for a in doc["animations"] if a.get("name", "animation_0") == animation)
    for ch in anim["channels"]:
        sampler = anim["samplers"][ch["sampler"]]
        interpolation = sampler.get("interpolation", "LINEAR")
        times = _accessor(doc, binary, sampler["input"])[:, 0]
        values = _accessor(doc, binary, sampler["output"])
        if interpolation == "CUBICSPLINE":  # (in-tangent, value, out-tangent) per key; tangents zero here
            assert not values[0::3].any() and not values[2::3].any()
            values = values[1::3]
        k = int(np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 1))
        if k == len(times) - 1 or interpolation == "STEP":
            v = values[k]
        else:
            u = (t - times[k]) / (times[k + 1] - times[k])
            rotation = ch["target"]["path"] == "rotation"
            if interpolation == "CUBICSPLINE":  # Hermite with zero tangents: a smoothstep blend, normalized
                u = 3 * u * u - 2 * u * u * u
                v = (1 - u) * values[k] + u * values[k + 1]
                v = v / np.linalg.norm(v) if rotation else v
            else:
                v = _slerp(values[k], values[k + 1], u) if rotation else (1 - u) * values[k] + u * values[k + 1]
        trs[ch["target"]["node"]][{"translation": "t", "rotation": "r", "scale": "s"}[ch["target"]["path"]]] = v
    parent = {c: i for i, n in enumerate(nodes) for c in n.get("children", [])}
    world = {}

    def matrix(i):
        if i not in world:
            m = np.eye(4)
            m[:3, :3] = _quat_matrix(trs[i]["r"]) * trs[i]["s"]
            m[:3, 3] = trs[i]["t"]
            if "matrix" in nodes[i]:  # never animated (glTF animates TRS nodes only)
                m = np.array(nodes[i]["matrix"], float).reshape(4, 4).T
            world[i] = (matrix(parent[i]) if i in parent else np.eye(4)) @ m
        return world[i]

    return {nodes[i].get("name"): matrix(i)[:3, 3] for i in range(len(nodes))}


@needs_rigs
@pytest.mark.parametrize("path, clip", [(MANNEQUINY, "run"), (MANNEQUINY, "fight_kick"), (CESIUM, "animation_0")],
                         ids=["mannequiny-run", "mannequiny-kick", "cesium-walk"])
def test_sampled_animations_pose_the_joints_where_the_file_does(path, clip):
    rig, clips = read_rig_animations(path, fps=30.0)
    motion = clips[clip]
    _, positions = _core.posed_joints(rig, motion)
    doc, binary = _glb(path)
    anim = next(a for a in doc["animations"] if a.get("name", "animation_0") == clip)
    start = min(_accessor(doc, binary, s["input"])[0, 0] for s in anim["samplers"])
    end = max(_accessor(doc, binary, s["input"])[-1, 0] for s in anim["samplers"])
    assert len(motion.rotations) == int(np.floor((end - start) * 30 + 1e-4)) + 1  # first key to last, both kept
    height = np.ptp(np.array(rig.rest_positions)[:, 1])
    for f in (0, len(motion.rotations) // 3, len(motion.rotations) - 1):
        expected = oracle_positions(path, clip, start + f / 30.0)
        for j, name in enumerate(rig.joint_names):
            np.testing.assert_allclose(positions[f, j], expected[name], atol=1e-4 * height, err_msg=f"{clip} {f} {name}")
    assert np.abs(np.diff(positions, axis=0)).max() > 1e-3 * height  # the clip moves


@needs_rigs
def test_every_clip_of_the_shared_rigs_is_read():
    _, clips = read_rig_animations(MANNEQUINY)
    assert sorted(clips) == sorted(["air_jump_anticipation", "dash", "fight_kick", "idle", "air_land", "fight_idle",
                                    "air_jump", "fight_punch", "idle_to_fight", "run"])
    _, clips = read_rig_animations(CESIUM, fps=24.0)
    assert list(clips) == ["animation_0"] and abs(clips["animation_0"].frame_time - 1 / 24) < 1e-12


def test_a_rig_without_animations_reads_none(tmp_path):
    from drape import character
    path = tmp_path / "rig.glb"
    avatar = drape._core.Avatar()
    avatar.rig = character.make_rig()
    drape._core.write_avatar(str(path), avatar)
    rig, clips = read_rig_animations(path)
    assert clips == {} and len(rig.joint_names) > 10
    with pytest.raises(_core.DrapeError, match="sampled at 0-1000 frames per second"):
        read_rig_animations(path, fps=0)


def _write_glb(path, doc, binary):
    text = json.dumps(doc).encode()
    text += b" " * (-len(text) % 4)
    body = struct.pack("<I", len(text)) + b"JSON" + text + struct.pack("<I", len(binary)) + b"BIN\0" + binary
    path.write_bytes(b"glTF" + struct.pack("<II", 2, 12 + len(body)) + body)


@needs_rigs
def test_step_keys_hold_each_value_until_the_next(tmp_path):
    doc, binary = _glb(MANNEQUINY)
    for anim in doc["animations"]:
        for sampler in anim["samplers"]:
            sampler["interpolation"] = "STEP"
    out = tmp_path / "step.glb"
    _write_glb(out, doc, binary)
    rig, clips = read_rig_animations(out, fps=45.0)  # frames between the 30 fps keys
    _, positions = _core.posed_joints(rig, clips["run"])
    anim = next(a for a in doc["animations"] if a["name"] == "run")
    start = min(_accessor(doc, binary, s["input"])[0, 0] for s in anim["samplers"])
    for f in (1, 7, 13):
        expected = oracle_positions(out, "run", start + f / 45.0, doc=doc)
        for j, name in enumerate(rig.joint_names):
            np.testing.assert_allclose(positions[f, j], expected[name], atol=1e-4, err_msg=f"{f} {name}")


@needs_rigs
def test_cubic_spline_keys_follow_their_hermite_curve(tmp_path):
    """Each sampler of the run rewritten as a cubic spline with zero tangents (a buffer view of
    in-tangent, value, out-tangent per key appended to the binary chunk)."""
    doc, binary = _glb(MANNEQUINY)
    binary = bytearray(binary)
    anim = next(a for a in doc["animations"] if a["name"] == "run")
    for sampler in anim["samplers"]:
        values = _accessor(doc, bytes(binary), sampler["output"]).astype(np.float32)
        spline = np.zeros((len(values), 3, values.shape[1]), np.float32)
        spline[:, 1] = values
        binary += b"\0" * (-len(binary) % 4)
        doc["bufferViews"].append({"buffer": 0, "byteOffset": len(binary), "byteLength": spline.nbytes})
        binary += spline.tobytes()
        accessor = dict(doc["accessors"][sampler["output"]], bufferView=len(doc["bufferViews"]) - 1, byteOffset=0,
                        count=3 * len(values))
        accessor.pop("min", None), accessor.pop("max", None)
        doc["accessors"].append(accessor)
        sampler["output"], sampler["interpolation"] = len(doc["accessors"]) - 1, "CUBICSPLINE"
    doc["buffers"][0]["byteLength"] = len(binary)
    out = tmp_path / "spline.glb"
    _write_glb(out, doc, bytes(binary))
    rig, clips = read_rig_animations(out, fps=45.0)
    _, positions = _core.posed_joints(rig, clips["run"])
    start = min(_accessor(doc, bytes(binary), s["input"])[0, 0] for s in anim["samplers"])
    for f in (1, 7, 13):
        expected = oracle_positions(out, "run", start + f / 45.0, doc=doc)
        for j, name in enumerate(rig.joint_names):
            np.testing.assert_allclose(positions[f, j], expected[name], atol=1e-4, err_msg=f"{f} {name}")


@needs_rigs
@pytest.mark.parametrize("edit, message", [
    (lambda doc: doc["accessors"][doc["animations"][0]["samplers"][0]["input"]].update(
        count=doc["accessors"][doc["animations"][0]["samplers"][0]["input"]]["count"] - 1),
     r"animation '.*' channel 0 has \d+ values for \d+ keys"),
    (lambda doc: doc["animations"][0]["samplers"][0].update(interpolation="BEZIER"), "unknown interpolation 'BEZIER'"),
    (lambda doc: doc["animations"][0]["channels"][0].update(sampler=999), "channel 0 names no sampler"),
    (lambda doc: doc["nodes"][doc["animations"][0]["channels"][0]["target"]["node"]].update(
        matrix=[1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]), "animates a node given by a matrix"),
], ids=["key-count", "interpolation", "sampler", "matrix-node"])
def test_a_broken_animation_gets_a_clear_error(tmp_path, edit, message):
    doc, binary = _glb(MANNEQUINY)
    edit(doc)
    out = tmp_path / "broken.glb"
    _write_glb(out, doc, binary)
    with pytest.raises(_core.DrapeError, match="broken.glb: " + message if message.startswith("animation") else message):
        read_rig_animations(out)


@needs_rigs
def test_keys_out_of_order_or_absurdly_long_are_refused(tmp_path):
    doc, binary = _glb(MANNEQUINY)
    times = doc["animations"][0]["samplers"][0]["input"]
    view = doc["bufferViews"][doc["accessors"][times]["bufferView"]]
    start = view.get("byteOffset", 0) + doc["accessors"][times].get("byteOffset", 0)
    keys = np.frombuffer(binary, np.float32, doc["accessors"][times]["count"], start).copy()
    for bad, message in ((keys[::-1], "key times must be finite, non-negative and increasing"),
                         (np.concatenate([keys[:-1], [3e38]]).astype(np.float32), "too long to sample")):
        patched = bytearray(binary)
        patched[start:start + 4 * len(keys)] = bad.tobytes()
        out = tmp_path / "bad.glb"
        _write_glb(out, doc, bytes(patched))
        with pytest.raises(_core.DrapeError, match=message):
            read_rig_animations(out)


@needs_rigs
def test_the_rig_medleys_play_every_clip_in_order_with_capture_noise():
    m = motion_library.make("mannequiny_clips")
    _, clips = read_rig_animations(MANNEQUINY)
    assert m.joint_names == clips["idle"].joint_names
    file, plan = motion_library.RIG_CLIPS["mannequiny_clips"]
    looped = lambda c: len(clips[c].rotations) - (1 if np.allclose(clips[c].rotations[0], clips[c].rotations[-1], atol=1e-4) else 0)
    assert len(m.rotations) == sum(looped(c) * n for c, n, _ in plan)
    assert {c for c, _, _ in plan} == set(clips)  # all ten
    ground = np.asarray(m.translations)[:, 0, [0, 2]]
    assert np.linalg.norm(ground - ground[0], axis=1).max() > 3.5  # the dash went out
    assert np.linalg.norm(ground[-1] - ground[0]) < 1.0  # and came back
    assert np.abs(np.diff(ground, axis=0)).max() < 0.5  # no jump between clips
    assert np.isfinite(m.rotations).all() and np.allclose(np.linalg.norm(m.rotations, axis=-1), 1, atol=1e-5)
    # The same clip with the noise: the studio's captures see real capture's jerk.
    features = drape.pose_features(m, fps=30.0)
    assert np.median(np.abs(features[:, 3:84:6])) > 100  # rad/s^3
    cesium = motion_library.make("cesium_walk")
    assert len(cesium.rotations) > 20 * 30 * 0.9
