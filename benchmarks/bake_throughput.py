"""Bake throughput inside Blender: Drape's bake (keys in bulk) against the same bake writing
its keys with keyframe_insert, over one long motion on the example avatar; and the size of the
saved .blend per 1,000 baked frames (against the same .blend before the bake, which holds
the motion's own keys). Prints JSON.

    .venv/bin/python benchmarks/bake_throughput.py --frames 10000            # bpy module
    blender -b --factory-startup --python benchmarks/bake_throughput.py -- --frames 10000

keyframe_insert costs more per key the longer a curve is, so its whole bake of 10,000 frames
takes a quarter of an hour. By default it is timed on the first --insert-frames frames (1,000)
and extrapolated to --frames with the cost a*n + b*n^2 fitted to the time at half of them and
at all of them; --insert-frames 0 times it over every frame.
"""
import argparse
import importlib
import json
import os
import sys
import tempfile
import time

import bpy
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(ROOT, "tests", "blender"))
import session  # noqa: E402


def write_long_clip(drape, frames: int, path: str) -> None:
    """Drape's default walk looped to `frames` frames at 30 fps (the seams do not matter here)."""
    walk = importlib.import_module(drape.__name__ + ".procedural").walk_turn_stop(fps=30.0, seconds=8.0)
    reps = -(-frames // walk.frames)
    rot = np.concatenate([walk.rotations] * reps)[:frames]
    trans = np.concatenate([walk.translations] * reps)[:frames]
    drape.write_bvh(path, drape._core.Motion(walk.joint_names, walk.parents, walk.offsets, rot, trans, 1 / 30))


def keyframe_insert_way(avatar, frames, z, marks=()):
    """What a script without bulk access does: set the property, insert a key, every frame.
    Returns the seconds taken when the first `m` frames were done, for each m in marks."""
    at, t0 = {}, time.perf_counter()
    for k, f in enumerate(frames):
        avatar["drape_z"] = z[k].tolist()
        avatar.keyframe_insert('["drape_z"]', frame=float(f), group="Drape latent z")
        if k + 1 in marks:
            at[k + 1] = time.perf_counter() - t0
    return at


def extrapolated(at: dict, total: int) -> float:
    """a*n + b*n^2 through the two timed points, at n = total."""
    (n1, t1), (n2, t2) = sorted(at.items())
    b = (t2 * n1 - t1 * n2) / (n1 * n2 * (n2 - n1))
    a = t1 / n1 - b * n1
    return a * total + b * total * total


def blend_sizes(frames: int) -> dict:
    """The saved .blend, uncompressed and compressed (Blender's zstd), in MB and MB per 1,000 frames."""
    out = {}
    for compress in (False, True):
        with tempfile.TemporaryDirectory() as folder:
            path = os.path.join(folder, "baked.blend")
            bpy.ops.wm.save_as_mainfile(filepath=path, compress=compress, copy=True)
            mb = os.path.getsize(path) / 1e6
        out["compressed" if compress else "uncompressed"] = {"MB": round(mb, 2),
                                                            "MB_per_1k_frames": round(mb * 1000 / frames, 3)}
    return out


def setup(addon, example, clip, frames):
    session.clear_scene()
    bpy.ops.drape.import_avatar(filepath=example)
    avatar = bpy.context.view_layer.objects.active
    bpy.ops.drape.import_motion(filepath=clip)
    avatar.drape.frame_start, avatar.drape.frame_end = 1, frames
    return avatar


def timed_bake(addon, scene, avatar, write):
    t0 = time.perf_counter()
    job = addon.bake.BakeJob(scene, avatar)
    job.sample(len(job.frames))
    job.release()
    t1 = time.perf_counter()
    z = job.rollout()
    t2 = time.perf_counter()
    written = write(job, z)
    t3 = time.perf_counter()
    n = len(job.key_frames)
    seconds = t3 - t0 if written is None else t2 - t0 + written
    return {"frames": n, "seconds": seconds, "frames_per_s": n / seconds,
            "stages_s": {"read_poses": t1 - t0, "rollout": t2 - t1, "write_keys": t3 - t2 if written is None else written}}


def main():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    p = argparse.ArgumentParser()
    p.add_argument("--frames", type=int, default=10000)
    p.add_argument("--insert-frames", type=int, default=1000,
                   help="frames keyframe_insert is timed on, extrapolated to --frames (0: all of them)")
    p.add_argument("--zip", default=os.path.join(ROOT, "build", "drape-blender.zip"))
    p.add_argument("--example", default=os.path.join(ROOT, "examples", "drape-example.glb"))
    args = p.parse_args(argv)
    if args.frames < 2 or args.insert_frames == 1 or not 0 <= args.insert_frames <= args.frames:
        p.error("--frames must be at least 2 and --insert-frames 0 (all) or between 2 and --frames")
    sample = args.insert_frames or args.frames
    bpy.ops.wm.read_factory_settings(use_empty=True)
    addon = session.enable_addon(args.zip)
    scene = bpy.context.scene
    clip = os.path.join(tempfile.mkdtemp(), "long_walk.bvh")
    write_long_clip(addon.drape, args.frames, clip)

    avatar = setup(addon, args.example, clip, args.frames)
    unbaked = blend_sizes(args.frames)
    drape_way = timed_bake(addon, scene, avatar, lambda job, z: job.commit(z))
    baked = blend_sizes(args.frames)
    sizes = {"motion_only": unbaked, "baked": baked,
             "bake_MB_per_1k_frames": {k: round((baked[k]["MB"] - unbaked[k]["MB"]) * 1000 / args.frames, 3)
                                       for k in baked}}

    def insert(job, z):
        at = keyframe_insert_way(avatar, job.key_frames[:sample], job.at_scene_frames(z), marks=(sample // 2, sample))
        return at[sample] if sample == args.frames else extrapolated(at, args.frames)

    avatar = setup(addon, args.example, clip, args.frames)
    insert_way = timed_bake(addon, scene, avatar, insert)
    insert_way["keyframe_insert_timed_on_frames"] = sample
    print(json.dumps({
        "blender": bpy.app.version_string,
        "latent_dim": 128, "curves": 128,
        "drape_bake": drape_way,
        "keyframe_insert_bake": insert_way,
        "speedup_whole_bake": insert_way["seconds"] / drape_way["seconds"],
        "speedup_key_writing": insert_way["stages_s"]["write_keys"] / drape_way["stages_s"]["write_keys"],
        "blend_file": sizes,
    }, indent=2))


if __name__ == "__main__":
    main()
