"""The example avatar file that ships with Drape until a trained one replaces it."""
from __future__ import annotations

import os

import numpy as np
import torch

from . import _core, character, motion_library, procedural
from .models.dynamics import LatentDynamics, export
from .motion import pose_features

NOTE = ("untrained: random force networks started near a stable spring-damper, with no pose force "
        "when standing; the latent motion is not learned from any capture")


def pooled_std(features: np.ndarray) -> np.ndarray:
    """Per-feature scale shared by all groups of a kind (|xi|, |omega|, ... and the two symmetry
    kinds): one smooth procedural clip says little about any single group's spread, and real
    mocap is far noisier, so a per-feature std would blow small ones up."""
    per_group = features[:, :84].reshape(len(features), 14, 6)
    kinds = per_group.transpose(0, 2, 1).reshape(len(features), 6, -1)
    group_std = np.repeat(kinds.std(axis=(0, 2))[None], 14, axis=0).reshape(-1)
    sym = features[:, 84:].reshape(len(features), 6, 2)
    sym_std = np.tile(sym.std(axis=(0, 1)), 6)
    return np.maximum(np.concatenate([group_std, sym_std]), 1e-3).astype(np.float32)


def make_example_model(path: os.PathLike | str, seed: int = 0, command: str = "") -> LatentDynamics:
    """Writes the untrained example avatar: the default character's rig and body, and dynamics at
    the paper's sizes; the pose-feature statistics come
    from Drape's own default motion."""
    torch.manual_seed(seed)
    model = LatentDynamics(frame_rate=30.0).init_at_rest().round_weights_to_bfloat16()
    f = pose_features(procedural.walk_turn_stop(fps=30.0), "drape")
    with torch.no_grad():
        model.feature_mean.copy_(torch.from_numpy(f.mean(0)))
        model.feature_std.copy_(torch.from_numpy(pooled_std(f)))
    model.zero_pose_force_at(torch.from_numpy(f[0]))  # the clip starts standing still
    model.joint_groups = _core.group_preset("drape")
    export(model, path, trained=False, command=command or f"python3 -m drape example-model --out {os.fspath(path)}",
           note=NOTE, rig=character.make_rig())
    return model


# Drape's three default motions, then the motion library's medleys (motion_library.py).
TRAINING_MOTIONS = ("spin_stop", "circle_walk", "walk_turn_stop", *motion_library.LIBRARY)
EXAMPLE_WORK = "build/example-captures"  # where the trained example's captures are kept
# How the trained example's captures are made, and the CMU clips' for cross-driving (Makefile).
CAPTURE_SETTINGS = dict(cameras=1, resolution=128, samples=16)
# Mannequiny's dash goes 4 m out and back: its cameras stand farther away than 3.5 m, so that
# none is inside the performance (the studio centres a performance on its mean position).
CAPTURE_RING_RADIUS = {"mannequiny_clips": 6.0}


def example_captures(workdir: os.PathLike | str, character: os.PathLike | str, progress=print) -> list:
    """Captures of Drape's default character (from the untrained example file) in a simulated
    skirt performing TRAINING_MOTIONS, each made once and kept in workdir."""
    import shutil
    from pathlib import Path

    from .studio.capture import capture
    from .studio.presets import settings

    folders = []
    for k, motion in enumerate(TRAINING_MOTIONS):
        folder = Path(workdir) / motion
        if not (folder / "meta.json").exists():
            shutil.rmtree(folder, ignore_errors=True)
            progress(f"capturing {motion} ({k + 1} of {len(TRAINING_MOTIONS)})")
            chosen = settings("default", **CAPTURE_SETTINGS, ring_radius=CAPTURE_RING_RADIUS.get(motion))
            capture(folder, chosen, motion=motion, character=character, progress=lambda _: None)
        folders.append(folder)
    return folders


def make_trained_example(path: os.PathLike | str, workdir: os.PathLike | str, character: os.PathLike | str,
                         iterations: int = 300, progress=print) -> dict:
    """Captures Drape's default character performing TRAINING_MOTIONS (example_captures),
    trains the latent dynamics on them and writes the trained example avatar. Returns the
    held-out figures (evaluation.dynamics.held_out)."""
    from .evaluation import dynamics as evaluation
    from .models.dynamics import export
    from .training import dynamics as training

    folders = example_captures(workdir, character, progress)
    data = training.load_training_data(folders)
    model, _ = training.train(data, training.Curriculum(iterations=iterations, batch=32), progress=progress)
    held_out = evaluation.held_out([evaluation.Method(evaluation.FULL, evaluation.for_trained(model), True)], data)
    for line in evaluation.held_out_lines(held_out):
        progress(line)
    export(model, path, trained=True,
           trained_on=f"Drape's procedural character in a simulated skirt: {', '.join(TRAINING_MOTIONS)} "
                      f"(captures in {workdir}, frontal view, {CAPTURE_SETTINGS['resolution']} px)",
           command=f"python3 -m drape example-model --trained --out {os.fspath(path)}",
           note=f"held-out latent MSE: {evaluation.held_out_summary(held_out)}. Trained on Drape's procedural "
                f"motions and its motion library (docs/motion-library.md), never on real mocap; "
                f"docs/dynamics-evaluation.md measures it on CMU clips",
           rig=data.rig, latents=data.space)
    return held_out


AVATAR_MOTIONS = ("spin_stop", "circle_walk")   # the shipped avatar trains on these
HELD_OUT_MOTIONS = ("walk_turn_stop",)          # and is evaluated on this one as well
AVATAR_ITERATIONS = 4000
AVATAR_GARMENT_WEIGHT = 1.0   # the skirt's simulated shape as a term (docs/avatar-evaluation.md)
# The studio knows its garment: the shipped avatar's latent is the simulated skirt's shape in the
# heading frame, not the frontal view's crop, which changes with where the character faces.
AVATAR_LATENT_FEATURES = "garment_shape"
AVATAR_BANK_ROWS = 1024  # at most this many training latents in the shipped avatar's bank
# walk_turn_stop walks 4 m: its ring stands wider so that no camera is inside the performance.
RING_RADIUS = {"walk_turn_stop": 6.5}


def avatar_captures(workdir: os.PathLike | str, character: os.PathLike | str, motions, progress=print) -> list:
    """Captures of Drape's character with the `avatar` preset (made once, kept in workdir)."""
    import shutil
    from pathlib import Path

    from .studio.capture import capture
    from .studio.presets import settings

    folders = []
    for motion in motions:
        folder = Path(workdir) / motion
        if not (folder / "meta.json").exists():
            shutil.rmtree(folder, ignore_errors=True)
            progress(f"capturing {motion} (avatar preset)")
            overrides = {"ring_radius": RING_RADIUS[motion]} if motion in RING_RADIUS else {}
            capture(folder, settings("avatar", **overrides), motion=motion, character=character,
                    progress=lambda _: None)
        folders.append(folder)
    return folders


def avatar_dynamics(path: os.PathLike | str, avatar_folders, library_workdir: os.PathLike | str,
                    character: os.PathLike | str, progress=print) -> None:
    """The shipped avatar's latent space and dynamics, written to `path`: garment_shape latents,
    which no camera setup changes, so the motion library's captures (example_captures) train
    the dynamics beside the avatar's own; its held-out motions are left out."""
    from .training import dynamics as training

    library = [f for f in example_captures(library_workdir, character, progress)
               if f.name not in AVATAR_MOTIONS + HELD_OUT_MOTIONS]
    data = training.load_training_data([*map(str, avatar_folders), *map(str, library)],
                                       extractor=AVATAR_LATENT_FEATURES)
    progress("training the avatar's latent dynamics")
    model, _ = training.train(data, training.Curriculum(iterations=300, batch=32), progress=progress)
    # Every training latent would be 2.8 MB of the file's 8; an even sample keeps the bank's spread.
    stride = -(-len(model.latent_bank) // AVATAR_BANK_ROWS)
    model.latent_bank = model.latent_bank[::stride].clone()
    export(model, path, trained=True, trained_on=", ".join(data.sources), rig=data.rig, latents=data.space,
           note="the shipped avatar's latent space and dynamics (example_model.avatar_dynamics)")


def make_avatar_example(path: os.PathLike | str, workdir: os.PathLike | str, character: os.PathLike | str,
                        library_workdir: os.PathLike | str = EXAMPLE_WORK, iterations: int = AVATAR_ITERATIONS,
                        progress=print) -> dict:
    """The shipped Gaussian avatar: Drape's character captured in its skirt (avatar preset), the
    latent dynamics (avatar_dynamics), then the avatar (small decoder config) trained on the
    avatar's captures in that latent space."""
    from .training import avatar as training

    folders = avatar_captures(workdir, character, AVATAR_MOTIONS, progress)
    dynamics = os.path.join(os.fspath(workdir), "avatar-dynamics.glb")
    avatar_dynamics(dynamics, folders, library_workdir, character, progress)
    return training.train_avatar_file(
        [str(f) for f in folders], os.fspath(path), config="small", dynamics=dynamics,
        schedule=training.Schedule(iterations=iterations, garment=AVATAR_GARMENT_WEIGHT),
        checkpoint=os.path.join(os.fspath(workdir), "avatar.ckpt"),
        command=f"python3 -m drape example-model --avatar --out {os.fspath(path)}", progress=progress)


def evaluate_avatar_example(report: os.PathLike | str, avatar: os.PathLike | str, workdir: os.PathLike | str,
                            character: os.PathLike | str, progress=print) -> dict:
    """docs/avatar-evaluation.md: the pose-only baseline trained on the avatar's captures as long
    as the avatar was, then both evaluated on every capture (the held-out motion included)."""
    import json
    from pathlib import Path

    from .evaluation import avatar as evaluation
    from .training import avatar as training

    folders = [str(f) for f in avatar_captures(workdir, character, AVATAR_MOTIONS + HELD_OUT_MOTIONS, progress)]
    baseline = Path(workdir) / "pose-only-baseline.glb"
    if not baseline.exists():
        progress("training the pose-only baseline")
        training.train_avatar_file(folders[: len(AVATAR_MOTIONS)], str(baseline), config="small",
                                   schedule=training.Schedule(iterations=AVATAR_ITERATIONS, pose_only=True,
                                                              garment=AVATAR_GARMENT_WEIGHT),
                                   dynamics=os.fspath(avatar), checkpoint=str(baseline) + ".ckpt", progress=progress)
    results, pictures = evaluation.evaluate(os.fspath(avatar), folders, str(baseline), stride=6, progress=progress)
    report = Path(report)
    strip = Path("images") / (report.stem + "-strip.png")
    (report.parent / "images").mkdir(parents=True, exist_ok=True)
    evaluation.strip(pictures, str(report.parent / strip))
    report.write_text(evaluation.markdown(results, "make avatar-evaluation", str(strip)))
    report.with_suffix(".json").write_text(json.dumps(results, indent=1))
    return results
