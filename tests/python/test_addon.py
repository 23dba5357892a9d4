"""The Blender add-on in real Blender: the zip installed into a temporary profile and enabled,
in the bpy module (Blender 5) and in Debian's Blender 3.4. Each check is a script in
tests/blender/ that asserts inside Blender and prints its findings."""
import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from conftest import MOCAP, RIGS, ROOT

SCRIPTS = ROOT / "tests" / "blender"
HOSTS = ["bpy", "blender-3.4"]


@pytest.fixture(scope="session")
def addon_zip(tmp_path_factory):
    """The zip as `make build` makes it, from the current sources."""
    out = tmp_path_factory.mktemp("addon") / "drape-blender.zip"
    subprocess.run([sys.executable, str(ROOT / "addon" / "package.py"), str(out)], check=True, capture_output=True)
    return str(out)


def profile_env(folder, **extra) -> dict:
    """The environment of a Blender whose user profile is `folder`. The folders are made first:
    Blender 3.4 silently falls back to ~/.config for a user folder that does not exist."""
    paths = {"BLENDER_USER_RESOURCES": folder, "BLENDER_USER_SCRIPTS": folder / "scripts",
             "BLENDER_USER_CONFIG": folder / "config"}
    for path in paths.values():
        path.mkdir(parents=True, exist_ok=True)
    return dict(os.environ, **{k: str(v) for k, v in paths.items()}, **extra)


def run_in_blender(host, script, args, tmp_path, timeout=900):
    if host == "blender-3.4" and shutil.which("blender") is None:
        pytest.skip("Debian's blender is installed by make")
    env = profile_env(tmp_path / "profile", PYTHONPATH=str(SCRIPTS))
    payload = json.dumps(args)
    command = ([sys.executable, str(SCRIPTS / script), "--", payload] if host == "bpy" else
               ["blender", "-b", "--factory-startup", "--python-exit-code", "1", "--python", str(SCRIPTS / script),
                "--", payload])
    r = subprocess.run(command, capture_output=True, text=True, timeout=timeout, env=env)
    lines = [l for l in r.stdout.splitlines() if l.startswith("DRAPE-RESULT ")]
    assert r.returncode == 0 and lines, (r.stdout + r.stderr)[-4000:]
    return json.loads(lines[-1][len("DRAPE-RESULT "):])


def run_in_blender_ui(script, args, tmp_path, *options):
    """A script in Debian's Blender's real UI on a virtual X server (Mesa's llvmpipe OpenGL)."""
    if shutil.which("blender") is None or shutil.which("xvfb-run") is None:
        pytest.skip("Debian's blender and xvfb are installed by make")
    env = profile_env(tmp_path / "profile", PYTHONPATH=str(SCRIPTS))
    r = subprocess.run(["xvfb-run", "-a", "-s", "-screen 0 1280x800x24", "blender", "--factory-startup", *options,
                        "--python-exit-code", "1", "--python", str(SCRIPTS / script), "--", json.dumps(args)],
                       capture_output=True, text=True, timeout=600, env=env, cwd=tmp_path)
    lines = [l for l in r.stdout.splitlines() if l.startswith("DRAPE-RESULT ")]
    assert lines, (r.stdout + r.stderr)[-4000:]
    return json.loads(lines[-1][len("DRAPE-RESULT "):])


@pytest.mark.parametrize("host", HOSTS)
def test_installs_and_imports_the_avatar_and_every_rig(host, addon_zip, example_path, tmp_path):
    result = run_in_blender(host, "check_import.py",
                            {"zip": addon_zip, "example": str(example_path), "rigs": [str(r) for r in RIGS]}, tmp_path)
    assert result["version"].startswith("3.4" if host == "blender-3.4" else ("4.", "5."))
    assert result["avatar"]["bones"] == 21
    assert set(result["rigs"]) == {r.name for r in RIGS}
    # The glTF materials come along (the witch's rendered white before), CesiumMan's texture too.
    assert {"Purple", "Skin", "Gold"} <= set(result["rigs"]["quaternius_witch.glb"]["materials"])
    assert result["rigs"]["cesium_man.glb"]["textures"] == ["1024x1024"]


@pytest.mark.parametrize("host", HOSTS)
def test_bakes_every_clip_exactly_and_keeps_old_bakes(host, addon_zip, example_path, tmp_path):
    result = run_in_blender(host, "check_bake.py",
                            {"zip": addon_zip, "example": str(example_path), "clips": [str(c) for c in MOCAP]}, tmp_path)
    assert set(result["clips"]) == {c.name for c in MOCAP}
    assert all(c["max_abs_diff"] <= 1e-5 for c in result["clips"].values())
    assert result["subrange"]["max_abs_diff"] <= 1e-6
    assert result["fps24"]["keys"] == 49 and result["fps24"]["max_abs_diff"] <= 1e-5


@pytest.mark.parametrize("host", HOSTS)
def test_bad_input_is_one_error_and_changes_nothing(host, addon_zip, example_path, tmp_path):
    witch = next(r for r in RIGS if "witch" in r.name)
    result = run_in_blender(host, "check_errors.py",
                            {"zip": addon_zip, "example": str(example_path), "rig": str(witch), "clip": str(MOCAP[0])},
                            tmp_path)
    assert len(result) == 14


def test_batch_bake_of_a_saved_shot(addon_zip, example_path, tmp_path):
    """The README's farm bake command as written, and as it fails: a wrong avatar name, and a
    profile without the add-on, each exit non-zero with the reason, and leave the shot as it was."""
    if shutil.which("blender") is None:
        pytest.skip("Debian's blender is installed by make")
    shot = tmp_path / "shot.blend"
    made = run_in_blender("blender-3.4", "make_shot.py", {"zip": addon_zip, "example": str(example_path),
                                                          "clip": str(MOCAP[0]), "shot": str(shot)}, tmp_path)
    assert made["avatar"] == "drape-example"
    (command,) = [c for c in _readme_commands() if c.startswith("blender -b shot.blend") and "drape.bake" in c]
    env = profile_env(tmp_path / "profile")
    unchanged = shot.read_bytes()

    wrong = subprocess.run(command.replace("'drape-example'", "'nobody'"), shell=True, cwd=tmp_path,
                           capture_output=True, text=True, timeout=600, env=env)
    assert wrong.returncode != 0 and "drape: error: no object named 'nobody'" in wrong.stderr, wrong.stderr[-3000:]
    bare = profile_env(tmp_path / "bare")
    missing = subprocess.run(command, shell=True, cwd=tmp_path, capture_output=True, text=True, timeout=600, env=bare)
    assert missing.returncode != 0 and "No module named 'drape_blender'" in missing.stderr, missing.stderr[-3000:]
    assert shot.read_bytes() == unchanged

    r = subprocess.run(command, shell=True, cwd=tmp_path, capture_output=True, text=True, timeout=600, env=env)
    assert r.returncode == 0, (r.stdout + r.stderr)[-3000:]
    baked = run_in_blender("blender-3.4", "read_shot.py", {"shot": str(shot), "avatar": made["avatar"]}, tmp_path)
    start, end = made["frames"]
    assert baked == {"curves": 128, "keys": end - start + 1}


@pytest.mark.parametrize("host", HOSTS)
def test_the_avatar_file_is_relative_packable_and_survives_a_project_move(host, addon_zip, example_path, tmp_path):
    result = run_in_blender(host, "check_farm_files.py", {"zip": addon_zip, "example": str(example_path),
                                                         "clip": str(MOCAP[0]), "dir": str(tmp_path)}, tmp_path)
    assert result["stored"] == "//avatars/hero.glb"
    assert result["moved_bake_keys"] > 100 and result["packed_bake_keys"] == result["moved_bake_keys"]
    assert result["packed_by_pack_all"] and result["unpacked_written"]
    assert result["made_relative"] == [False, "//avatars/hero.glb"]
    assert result["flamenco_job_type"] == ["drape_batch.js"] and result["flamenco_job_type_same"]
    assert "no such folder" in result["flamenco_missing_folder"], result["flamenco_missing_folder"]


@pytest.mark.parametrize("host", HOSTS)
def test_any_armature_drives_an_avatar_live_and_its_bake(host, addon_zip, example_path, tmp_path):
    witch = next(r for r in RIGS if "witch" in r.name)
    result = run_in_blender(host, "check_follow.py", {"zip": addon_zip, "example": str(example_path), "rig": str(witch),
                                                     "clip": str(MOCAP[0])}, tmp_path)
    assert result["pose"]["rotation_rad"] < 2e-5 and result["pose"]["position_m"] < 1e-5, result["pose"]
    assert result["bake_keys"] == 90 and result["bake_vs_core"] < 1e-4, result
    assert result["released"]
    errors = result["errors"]
    assert "own armature" in errors["own armature"] and "armature" in errors["a mesh"], errors
    assert "scaled" in errors["scaled"], errors
    assert "Stop Following" in errors["motion while following"], errors
    assert "turned after Follow" in errors["turned"] and "is gone" in errors["source deleted"], errors


@pytest.mark.parametrize("host", HOSTS)
def test_every_panel_text_fits_the_default_sidebar(host, addon_zip, example_path, tmp_path):
    witch = next(r for r in RIGS if "witch" in r.name)
    result = run_in_blender(host, "check_panel.py", {"zip": addon_zip, "example": str(example_path), "rig": str(witch),
                                                    "clip": str(MOCAP[0])}, tmp_path)
    assert result == {"unbaked": [], "baked_following_rendering": [], "two_following": [],
                      "two_following_lines": result["two_following_lines"]}, result
    assert result["two_following_lines"] >= 2


def test_the_interactive_bake_cancels_with_esc_and_is_one_undo_step(addon_zip, example_path, tmp_path):
    """In Blender's real UI: Debian's Blender on a virtual X server, with simulated key presses."""
    result = run_in_blender_ui("check_modal.py", {"zip": addon_zip, "example": str(example_path),
                                                  "clip": str(MOCAP[-1])}, tmp_path, "--enable-event-simulate")
    assert result == {"modal_bake_keys": result["modal_bake_keys"], "esc_kept_bake": True,
                      "undo_removed_bake": True, "redo_restored_bake": True}


AVATAR = ROOT / "examples" / "drape-avatar.glb"


@pytest.fixture(scope="module")
def short_walk(tmp_path_factory):
    """The first 24 frames of Drape's walk, on the shipped avatar's own skeleton."""
    import drape
    from drape import procedural
    walk = procedural.walk_turn_stop(fps=30.0)
    n = 24
    clip = drape._core.Motion(list(walk.joint_names), walk.parents, walk.offsets, walk.rotations[:n],
                              walk.translations[:n], walk.frame_time)
    path = tmp_path_factory.mktemp("walk") / "walk24.bvh"
    drape.write_bvh(path, clip)
    return path


def _png(path):
    from PIL import Image
    with Image.open(path) as im:
        return np.asarray(im.convert("RGBA"), dtype=np.float32) / 255


@pytest.mark.parametrize("host", HOSTS)
def test_avatar_renders_in_the_scene_with_meshes_shadows_and_the_cli_pixels(host, addon_zip, short_walk, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    result = run_in_blender(host, "check_render.py",
                            {"zip": addon_zip, "avatar": str(AVATAR), "motion": str(short_walk), "out": str(out)},
                            tmp_path)
    # Blender's projection of known points, through every sensor fit, shift and pixel aspect.
    assert max(result["camera_pixel_error"].values()) < 1e-3, result["camera_pixel_error"]
    assert "perspective" in result["ortho"]
    # The cube hides the legs behind it, the avatar the wall behind it.
    hidden = result["cube_hides_legs"]
    assert hidden["pixels"] > 100 and hidden["layer_alpha_max"] < 0.02 and hidden["composite_still_blue"] > 0.99, hidden
    over = result["avatar_hides_wall"]
    assert over["pixels"] > 500 and over["composite_green"] < 0.01, over
    # The composite is the core's layer over the scene's own render (8-bit rounding apart).
    assert result["composite_vs_core"]["max"] <= 3 and result["composite_vs_core"]["mean"] < 0.5, result
    assert result["animation_vs_frame"] == 0
    assert result["edited_key_pixels"] > 100, result["edited_key_pixels"]
    assert "not baked" in result["unbaked"] and result["unbaked_left_no_file"]
    assert result["shadow"]["pixels_darker"] > 200 and not result["shadow"]["proxy_seen_by_camera"], result["shadow"]

    # `drape render` gives the avatar the same pixels for the same camera and latents.
    frames = tmp_path / "cli"
    r = subprocess.run([sys.executable, "-m", "drape", "render", str(AVATAR), str(short_walk), "--out", str(frames),
                        "--camera", str(out / "camera.json"), "--latents", str(out / "latents.npz"), "--samples", "2"],
                       capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    cli = _png(frames / f"frame_{result['layer_motion_frame']:04d}.png")
    blender = _png(out / "layer.png")
    weight = np.maximum(cli[..., 3:], blender[..., 3:])
    difference = np.abs(cli * np.concatenate([cli[..., 3:]] * 3 + [np.ones_like(weight)], axis=2) -
                        blender * np.concatenate([blender[..., 3:]] * 3 + [np.ones_like(weight)], axis=2))
    assert blender[..., 3].sum() > 1000
    assert difference.max() < 4 / 255 and difference.mean() < 0.2 / 255, (difference.max() * 255, difference.mean() * 255)

    if host == "blender-3.4":  # the README's farm commands on the saved shot give F12's frame
        env = profile_env(tmp_path / "profile")
        commands = _readme_render_commands()
        assert len(commands) == 2
        for command in commands:
            r = subprocess.run(command, shell=True, cwd=out, capture_output=True, text=True, timeout=600, env=env)
            assert r.returncode == 0, (r.stdout + r.stderr)[-3000:]
        assert np.array_equal(_png(out / "cli_0010.png"), _png(out / "composite.png"))
        assert np.array_equal(_png(out / "frame_10.png"), _png(out / "composite.png"))
        # A frame the bake does not cover fails the whole command, and writes no frame.
        r = subprocess.run(commands[0].replace("shot.blend", "unbaked.blend"), shell=True, cwd=out,
                           capture_output=True, text=True, timeout=600, env=env)
        assert r.returncode != 0 and "is not baked" in r.stderr, (r.stdout + r.stderr)[-3000:]
        assert not list(out.glob("cli_003*.png"))


def test_the_readme_lines_install_and_enable_the_addon_in_the_bpy_module(tmp_path):
    """Pasted as written: the install once, then a new process that enables it."""
    import re
    text = (ROOT / "README.md").read_text()
    install, enable = [b for b in re.findall(r"```python\n(.*?)```", text, re.S)
                       if "package_install_files" in b or "addon_utils.enable" in b]
    env = profile_env(tmp_path / "profile")
    r = subprocess.run([sys.executable, "-c", install], cwd=ROOT, capture_output=True, text=True, timeout=300, env=env)
    assert r.returncode == 0, r.stderr[-2000:]
    check = enable + "\nimport bpy\nprint('DRAPE-ENABLED', hasattr(bpy.types.Object, 'drape'), 'bake' in dir(bpy.ops.drape))\n"
    r = subprocess.run([sys.executable, "-c", check], cwd=ROOT, capture_output=True, text=True, timeout=300, env=env)
    assert r.returncode == 0 and "DRAPE-ENABLED True True" in r.stdout, (r.stdout + r.stderr)[-2000:]


def _readme_commands() -> list:
    """Every command of the README's sh blocks, continuation lines joined."""
    import re
    text = (ROOT / "README.md").read_text()
    lines = [l for b in re.findall(r"```sh\n(.*?)```", text, re.S) for l in b.replace("\\\n", " ").splitlines()]
    return [l.strip() for l in lines if l.strip()]


def _readme_render_commands() -> list:
    """The README's commands that render a saved shot with its avatars."""
    return [l for l in _readme_commands() if l.startswith("blender -b shot.blend") and
            (" -a" in l or "render_frame" in l)]


def test_the_viewport_draws_the_gaussians_depth_tested_and_follows_frames_and_keys(addon_zip, short_walk, tmp_path):
    """In Debian's Blender's real UI on a virtual X server (Mesa's llvmpipe OpenGL)."""
    result = run_in_blender_ui("check_viewport.py", {"zip": addon_zip, "avatar": str(AVATAR),
                                                     "motion": str(short_walk), "out": str(tmp_path)}, tmp_path)
    assert "llvmpipe" in result["renderer"] or result["renderer"]
    assert result["avatar_pixels"] > 5000
    # Where the cube stands in front of the legs the Gaussians do not show; without it they do.
    assert result["avatar_behind_cube"] > 0.9 * result["cube_pixels"] > 1000, result
    assert result["avatar_shows_through_cube"] == 0, result
    assert result["frame_change"] > 1000 and result["edited_key"] > 1000, result
    assert set(result["redraw_ms"]) == {"0", "16384", "65536", "262144"}
    assert result["f12_vs_render_frame"] == 0 and result["f12_mean"] > 0.05, result


def test_the_bake_benchmark_runs_and_extrapolates_keyframe_insert(addon_zip, example_path, tmp_path):
    """benchmarks/bake_throughput.py at a small size (docs/benchmarks.md runs it at 10,000 frames)."""
    env = profile_env(tmp_path / "profile")
    r = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "bake_throughput.py"), "--frames", "300",
                        "--insert-frames", "100", "--zip", addon_zip, "--example", str(example_path)],
                       capture_output=True, text=True, timeout=600, env=env)
    assert r.returncode == 0, r.stderr[-2000:]
    result = json.loads(r.stdout[r.stdout.index("{\n"):])
    assert result["drape_bake"]["frames"] == result["keyframe_insert_bake"]["frames"] == 300
    assert result["keyframe_insert_bake"]["keyframe_insert_timed_on_frames"] == 100
    assert result["keyframe_insert_bake"]["stages_s"]["write_keys"] > result["drape_bake"]["stages_s"]["write_keys"]
    assert result["blend_file"]["bake_MB_per_1k_frames"]["uncompressed"] > 0


def test_a_batch_of_saved_shots_bakes_and_renders_through_blender(addon_zip, tmp_path):
    """drape batch with .blend shots: the bake by the add-on saved as a copy, render chunks by
    its render_frame, in Debian's Blender with the add-on in its profile; a shot with no camera
    fails alone, with Blender's reason."""
    if shutil.which("blender") is None:
        pytest.skip("Debian's blender is installed by make")
    made = {}
    for name, camera in (("shot", True), ("plain", False)):
        made = run_in_blender("blender-3.4", "make_shot.py", {"zip": addon_zip, "example": str(AVATAR), "clip": str(MOCAP[0]),
                                                              "shot": str(tmp_path / f"{name}.blend"), "camera": camera},
                              tmp_path)
    listing = tmp_path / "shots.toml"
    listing.write_text('chunk = 2\n[[shots]]\nname = "sh010"\nblend = "shot.blend"\nframes = [1, 4]\nseeds = [1]\n'
                       '[[shots]]\nname = "nocam"\nblend = "plain.blend"\nframes = [1, 2]\n')
    r = subprocess.run([sys.executable, "-m", "drape", "batch", str(listing), "--workers", "1", "--retries", "1"],
                       capture_output=True, text=True, timeout=900, cwd=ROOT, env=profile_env(tmp_path / "profile"))
    assert r.returncode == 1, (r.stdout + r.stderr)[-3000:]
    assert "drape: error: render:nocam:rest:1-2: Blender failed (exit code 1): Cannot render, no camera" in r.stderr, \
        r.stderr[-3000:]
    assert "4 tasks done" in r.stdout and "1 failed, 1 retried" in r.stdout, r.stdout
    out = tmp_path / "shots-out" / "sh010" / "seed1"
    frames = [_png(out / "frames" / f"frame_{f:04d}.png") for f in range(1, 5)]
    assert all(f.shape == (48, 48, 4) and (f[..., :3].max(axis=2) > 0.2).sum() > 30 for f in frames)
    assert not np.array_equal(frames[0], frames[3])
    baked = run_in_blender("blender-3.4", "read_shot.py", {"shot": str(out / "baked.blend"), "avatar": made["avatar"]},
                           tmp_path)
    assert baked == {"curves": 128, "keys": 4}


def test_a_killed_blend_bake_resumes_from_its_last_keyed_state(addon_zip, tmp_path):
    """A .blend shot's farm bake saves a copy every `checkpoint` frames; killed (SIGKILL, Blender
    and all) after one, it leaves no baked.blend, and run again it continues from the copy's last
    keyed state, its keys within 1e-6 of one uninterrupted bake of the range."""
    import signal
    import time
    if shutil.which("blender") is None:
        pytest.skip("Debian's blender is installed by make")
    made = run_in_blender("blender-3.4", "make_shot.py", {"zip": addon_zip, "example": str(AVATAR), "clip": str(MOCAP[0]),
                                                          "shot": str(tmp_path / "shot.blend")}, tmp_path)
    listing = tmp_path / "shots.toml"
    listing.write_text('checkpoint = 5\n[[shots]]\nname = "long"\nblend = "shot.blend"\nframes = [1, 91]\n'
                       'stiffness = 1.5\nrender = false\n')
    out = tmp_path / "shots-out" / "long" / "rest"
    command = [sys.executable, "-m", "drape", "batch", str(listing), "--task", "bake:long:rest"]
    env = profile_env(tmp_path / "profile")
    first = subprocess.Popen(command, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             start_new_session=True)
    deadline = time.time() + 300
    while not (out / "baked.checkpoint.json").exists() and first.poll() is None and time.time() < deadline:
        time.sleep(0.01)
    os.killpg(first.pid, signal.SIGKILL)
    first.wait()
    assert (out / "baked.checkpoint.blend").exists() and not (out / "baked.blend").exists()
    again = subprocess.run(command, cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0 and "(resumed the bake at frame " in again.stdout, again.stdout + again.stderr[-2000:]
    assert not (out / "baked.checkpoint.blend").exists()
    keys = {}
    for name, shot, extra in (("farm", out / "baked.blend", {}), ("once", tmp_path / "shot.blend",
                                                                  {"frames": [1, 91], "stiffness": 1.5})):
        run_in_blender("blender-3.4", "bake_keys.py", {"zip": addon_zip, "shot": str(shot), "avatar": made["avatar"],
                                                       "out": str(tmp_path / f"{name}.json"), **extra}, tmp_path)
        keys[name] = np.array(json.loads((tmp_path / f"{name}.json").read_text()))
    # As any bake that continues a bake: the velocity comes back from keys in float32 (README).
    assert keys["farm"].shape == (128, 91, 2)
    np.testing.assert_array_equal(keys["farm"][..., 0], keys["once"][..., 0])
    assert np.abs(keys["farm"] - keys["once"]).max() <= 1e-6
