"""Presets resolve every skeleton in ../shared/data by its joint names."""
import json
import struct

import pytest

import drape

from conftest import MOCAP, RIGS

EXPECTED_RIG_PRESETS = {"cesium_man": "cesium_man", "mannequiny-0.3.0": "mannequiny",
                        "quaternius_casual_woman": "quaternius", "quaternius_witch": "quaternius"}


def skin_joint_names(glb_path):
    data = glb_path.read_bytes()
    (length,) = struct.unpack_from("<I", data, 12)
    gltf = json.loads(data[20:20 + length])
    return [gltf["nodes"][j]["name"] for j in gltf["skins"][0]["joints"]]


@pytest.mark.parametrize("rig", RIGS, ids=lambda p: p.stem)
def test_every_shared_rig_resolves(rig):
    groups = drape.joint_groups(skin_joint_names(rig))
    assert groups.preset == EXPECTED_RIG_PRESETS[rig.stem]
    assert all(len(groups.joints_in(g)) > 0 for g in range(14))


@pytest.mark.parametrize("clip", MOCAP, ids=lambda p: p.stem)
def test_every_shared_clip_resolves(clip):
    groups = drape.joint_groups(drape.read_bvh(clip))
    assert groups.preset in {"cmu", "cmu_3dsmax", "poser"}


def test_drapes_own_skeleton_resolves():
    from drape import procedural
    assert drape.joint_groups(procedural.JOINT_NAMES).preset == "drape"


def test_a_json_mapping_file(tmp_path):
    from drape import procedural
    path = tmp_path / "map.json"
    path.write_text(json.dumps(drape._core.group_preset("drape")))
    assert drape.joint_groups(procedural.JOINT_NAMES, str(path)).preset == "explicit"
    path.write_text("[1, 2]")
    with pytest.raises(drape.DrapeError, match="JSON object"):
        drape.joint_groups(procedural.JOINT_NAMES, str(path))
