"""python3 -m drape: rollout (or bake), render, batch, info, demo, capture, benchmarks, the example model."""
from __future__ import annotations

import argparse
import os
import sys

import numpy as np

from . import _core
from .gains import HELP
from .latents import EXTRACTORS


def _gain(text: str) -> float:
    value = float(text)
    if not np.isfinite(value) or value < 0:
        raise argparse.ArgumentTypeError(f"gain must be a finite number >= 0, got {text}")
    return value


def _add_gains(p: argparse.ArgumentParser) -> None:
    p.add_argument("--stiffness", type=_gain, default=1.0, help="alpha_spring, default 1. " + HELP["stiffness"])
    p.add_argument("--damping", type=_gain, default=1.0, help="alpha_damp, default 1. " + HELP["damping"])
    p.add_argument("--pose-response", type=_gain, default=1.0,
                   help="alpha_pose, default 1. " + HELP["pose_response"])


def _resolution(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"resolution is WIDTHxHEIGHT, got {text}") from None
    if not (8 <= w <= 16384 and 8 <= h <= 16384):
        raise argparse.ArgumentTypeError(f"resolution {text} is outside 8..16384 pixels a side")
    return w, h


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python3 -m drape", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("rollout", aliases=["bake"], help="roll the latent dynamics out over a BVH motion (bake "
                       "is the same without Blender: drape bake MODEL MOTION.bvh --out latents.npz)")
    p.add_argument("model", help="avatar file (.glb)")
    p.add_argument("motion", help="motion (.bvh)")
    p.add_argument("--out", required=True, help="z as .npy, or z, v and the frame rate as .npz")
    p.add_argument("--init", default="rest", help="rest | bank:N | seed:N (default rest)")
    p.add_argument("--groups", default=None, help="joint-group preset name or JSON mapping (default: auto)")
    p.add_argument("--threads", type=int, default=2)
    _add_gains(p)

    p = sub.add_parser("render", help="render the decoded avatar over a motion, without Blender")
    p.add_argument("avatar", help="avatar file with a Gaussian avatar (.glb)")
    p.add_argument("motion", help="motion (.bvh), retargeted onto the avatar unless on its skeleton")
    p.add_argument("--out", required=True, help="folder for the frames (frame_NNNN.png or .exr)")
    p.add_argument("--camera", default="front",
                   help="front | orbit (both follow the character) | a camera JSON file (K, world_to_camera, width, "
                        "height; or a capture's cameras.json)")
    p.add_argument("--resolution", type=_resolution, default=None,
                   help="WIDTHxHEIGHT (default 512x512, or a camera file's own)")
    p.add_argument("--format", choices=["png", "exr"], default="png", help="png (RGBA) or exr (RGBA + depth layers)")
    p.add_argument("--animation", default=None, help="also write an animation of the frames: .gif, or .mp4 (ffmpeg)")
    p.add_argument("--latents", default=None, help="z from a bake (.npz or .npy) instead of the dynamics' rollout")
    p.add_argument("--samples", type=int, default=1,
                   help="rays per pixel side, filtered down (1-4; the Blender add-on's default is 2)")
    p.add_argument("--groups", default=None, help="joint groups of the motion for retargeting (default: auto)")
    p.add_argument("--threads", type=int, default=0, help="threads (default: all)")
    _add_gains(p)

    from .farm.command import add_parser as add_batch_parser
    add_batch_parser(sub)

    p = sub.add_parser("info", help="describe an avatar file, or (--system) this machine's kernel paths")
    p.add_argument("model", nargs="?")
    p.add_argument("--system", action="store_true",
                   help="the CPU and the instruction-set path each kernel takes on it (DRAPE_ISA lowers it)")

    p = sub.add_parser("demo", help="roll the example model out over Drape's default motion and plot it")
    p.add_argument("--model", default=None, help="avatar file (default: the shipped example)")
    p.add_argument("--out", default="build/demo", help="output folder (default build/demo)")
    _add_gains(p)

    p = sub.add_parser("bench", help="benchmarks, printed as JSON")
    p.add_argument("what", choices=["dynamics", "render", "decoder", "batch"])
    p.add_argument("--frames", type=int, default=2000, help="rollout steps per measurement")
    p.add_argument("--quick", action="store_true", help="fewer repeats, no torch.compile (for tests)")
    p.add_argument("--avatar", default="examples/drape-avatar.glb",
                   help="decoder: the avatar whose whole frame is timed (default: the shipped one)")
    p.add_argument("--picture", default=None, help="batch: also draw which worker ran which task when (a .png)")

    p = sub.add_parser("capture", help="make a synthetic multi-view capture in Blender (docs/dataset-format.md)")
    p.add_argument("--out", required=True, help="a new (or empty) folder for the dataset")
    p.add_argument("--preset", default="default", help="tiny | default | full (default: default)")
    p.add_argument("--motion", default="spin_stop",
                   help="a procedural motion (walk_turn_stop, circle_walk, spin_stop), one of the motion "
                        "library's (medley_00 ... medley_07, mannequiny_clips, cesium_walk; docs/motion-library.md) "
                        "or a BVH file")
    p.add_argument("--character", default=None, help="an avatar file or any rigged glTF (default: Drape's own)")
    p.add_argument("--cameras", type=int, default=None, help="cameras in the ring (the frontal one comes on top)")
    p.add_argument("--resolution", type=int, default=None, help="image width and height in pixels")
    p.add_argument("--samples", type=int, default=None, help="Cycles samples per pixel")
    p.add_argument("--seconds", type=float, default=None, help="capture only the motion's first seconds")

    p = sub.add_parser("train-dynamics", help="train the latent dynamics model on captures")
    p.add_argument("captures", nargs="+", help="capture folders (python3 -m drape capture) of one character")
    p.add_argument("--out", required=True, help="the avatar file to write (.glb)")
    p.add_argument("--iterations", type=int, default=600)
    p.add_argument("--batch", type=int, default=32)
    p.add_argument("--lr", type=float, default=5e-5, help="Adam's learning rate (default: the paper's 5e-5)")
    p.add_argument("--latent-dim", type=int, default=128)
    p.add_argument("--train-fraction", type=float, default=0.7, help="each capture's first part that trains")
    p.add_argument("--latent-features", default="masked_crop", choices=sorted(EXTRACTORS),
                   help="what the latent is fitted to (python/drape/latents.py): masked_crop, the frontal "
                        "view's crop (default; the paper's frontal image); garment_shape, the simulated garment "
                        "in the character's heading frame")
    p.add_argument("--integrator", default="implicit_spring_damper",
                   choices=["implicit_spring_damper", "semi_implicit_euler"],
                   help="the update (default: stable at any gains; semi_implicit_euler: the paper's)")
    p.add_argument("--seed", type=int, default=0)

    p = sub.add_parser("train-avatar", help="train the Gaussian avatar (maps, encoder, decoder) on captures")
    p.add_argument("captures", nargs="+", help="capture folders (python3 -m drape capture) of one character")
    p.add_argument("--out", required=True, help="the avatar file to write (.glb)")
    p.add_argument("--config", default="small", help="decoder preset (paper, small, tiny) or a JSON file (default small)")
    p.add_argument("--iterations", type=int, default=2000)
    p.add_argument("--views", type=int, default=2, help="frame-and-camera views rendered per iteration")
    p.add_argument("--lr", type=float, default=1.0, help="factor on every learning rate (default 1)")
    p.add_argument("--dynamics", default=None,
                   help="a trained avatar file whose dynamics and latent space to keep (default: train them here)")
    p.add_argument("--dynamics-iterations", type=int, default=300)
    p.add_argument("--train-fraction", type=float, default=0.7, help="each capture's first part that trains")
    p.add_argument("--latent-features", default=None, choices=sorted(EXTRACTORS),
                   help="what the latent is fitted to, as for train-dynamics (default masked_crop; with "
                        "--dynamics, that file's latent space)")
    p.add_argument("--checkpoint", default=None, help="where to keep the training state (default OUT.ckpt)")
    p.add_argument("--resume", action="store_true", help="continue from the checkpoint")
    p.add_argument("--pose-only", action="store_true", help="the paper's baseline: the decoder without the latent")
    p.add_argument("--garment-weight", type=float, default=0.0,
                   help="weight of the term that holds the skirt's Gaussians to the captures' simulated skirt "
                        "(metres; default 0, off)")
    p.add_argument("--rollout-share", type=float, default=0.0,
                   help="share of training views whose latent is the dynamics' rollout over the capture's motion "
                        "instead of the extracted one, so the decoder learns what rollouts give it (0-1; default 0)")
    p.add_argument("--seed", type=int, default=0)

    p = sub.add_parser("evaluate-dynamics", help="evaluate a trained model on captures (markdown report)")
    p.add_argument("model")
    p.add_argument("captures", nargs="+")
    p.add_argument("--out", required=True, help="the markdown report (the JSON goes beside it)")
    p.add_argument("--clips", nargs="*", default=[], help="BVH clips for cross-driving")
    p.add_argument("--mocap-captures", nargs="*", default=[],
                   help="captures of the character performing held-out mocap (python3 -m drape capture --motion "
                        "CLIP.bvh): cross-driving against the garment's truth")
    p.add_argument("--frames", type=int, default=20000, help="length of the stability rollouts")
    p.add_argument("--train-fraction", type=float, default=0.7, help="the split the model was trained with")
    p.add_argument("--ablation-iterations", type=int, default=300,
                   help="training iterations of the ablations, as many as the model had (0: no ablations)")

    p = sub.add_parser("evaluate-avatar", help="PSNR/SSIM of a trained avatar on held-out captures (markdown report)")
    p.add_argument("avatar")
    p.add_argument("captures", nargs="+", help="captures to evaluate on (other motions than the avatar trained on)")
    p.add_argument("--baseline", default=None, help="a pose-only avatar (train-avatar --pose-only) to compare with")
    p.add_argument("--out", required=True, help="the markdown report (the JSON and the picture strip go beside it)")
    p.add_argument("--stride", type=int, default=3, help="evaluate every N-th frame (default 3)")

    p = sub.add_parser("example-model", help="write the example avatar file (untrained, or --trained)")
    p.add_argument("--out", required=True)
    p.add_argument("--trained", action="store_true",
                   help="capture the default character, train on it (minutes), write the trained example")
    p.add_argument("--avatar", action="store_true",
                   help="capture the default character for appearance and train the Gaussian avatar on it (an hour "
                        "or more; examples/drape-avatar.glb is made this way)")
    p.add_argument("--iterations", type=int, default=None, help="--avatar: training iterations (default 4000)")
    p.add_argument("--avatar-evaluation", action="store_true",
                   help="train the pose-only baseline on the shipped avatar's captures and write the evaluation "
                        "report to --out (docs/avatar-evaluation.md is made this way)")
    p.add_argument("--work", default=None,
                   help="where --trained and --avatar keep their captures (default build/example-captures, "
                        "build/avatar-captures; --avatar trains its dynamics on build/example-captures' motion "
                        "library too)")
    return parser


def _output_suffixes(args) -> tuple | None:
    """The suffixes a command's --out file may have (None: its --out is a folder, or it has none)."""
    if args.command in ("rollout", "bake"):
        return (".npy", ".npz")
    if args.command in ("train-dynamics", "train-avatar"):
        return (".glb",)
    if args.command in ("evaluate-dynamics", "evaluate-avatar"):
        return (".md",)
    if args.command == "example-model":
        return (".md",) if args.avatar_evaluation else (".glb",)
    return None


def check_output_file(path: str, suffixes: tuple) -> None:
    """Refuses, before any work, an output file whose suffix is not one the command writes or
    whose folder does not exist (nothing is created on the way)."""
    name = os.path.basename(path)
    suffix = os.path.splitext(name)[1].lower()
    if not name or suffix not in suffixes:
        raise _core.DrapeError(f"--out {path}: give a file ending in {' or '.join(suffixes)}")
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise _core.DrapeError(f"--out {path}: no such folder {folder}")


def _rollout(args) -> int:
    from .avatar import load
    from .motion import read_bvh

    model = load(args.model)
    result = model.require_dynamics().rollout(read_bvh(args.motion), groups=args.groups, init=args.init,
                                    stiffness=args.stiffness, damping=args.damping,
                                    pose_response=args.pose_response, threads=args.threads)
    out = args.out
    with open(out, "wb") as f:  # a file object: NumPy would append its own suffix to a path
        if out.lower().endswith(".npz"):
            np.savez(f, z=result.z, v=result.v, frame_rate=result.frame_rate)
        else:
            np.save(f, result.z)
    status = "" if model.trained else " (UNTRAINED model)"
    print(f"wrote {out}: {result.z.shape[0]} frames x {result.z.shape[1]} latents at {result.frame_rate:g} fps{status}")
    return 0


def _train_dynamics(args) -> int:
    import shlex

    from .evaluation import dynamics as ev
    from .models.dynamics import export
    from .training import dynamics as training

    if args.iterations < 1 or args.batch < 1 or not args.lr > 0 or args.latent_dim < 1:
        raise _core.DrapeError("--iterations, --batch, --latent-dim must be positive, and so must --lr")
    data = training.load_training_data(args.captures, args.train_fraction, args.latent_dim, args.latent_features)
    print(f"{len(data.sequences)} captures, latent space of {data.space.projection.shape[0]} dimensions from "
          f"{sum(s.split for s in data.sequences)} training frames")
    curriculum = training.Curriculum(iterations=args.iterations, batch=args.batch, lr=args.lr, seed=args.seed)
    model, _ = training.train(data, curriculum, model=training.init_model(data, args.integrator, args.seed))
    held_out = ev.held_out([ev.Method(ev.FULL, ev.for_trained(model), True)], data)
    print("\n".join(ev.held_out_lines(held_out)))
    typed = argv_for_provenance()
    command = "python3 -m drape " + " ".join(shlex.quote(a) for a in typed) if typed else ""
    export(model, args.out, trained=True, trained_on=", ".join(data.sources), command=command,
           note="held-out latent MSE: " + ev.held_out_summary(held_out), rig=data.rig, latents=data.space)
    print(f"wrote {args.out} (trained)")
    return 0


def _train_avatar(args) -> int:
    import shlex

    from .training import avatar as training

    if args.iterations < 1 or args.views < 1 or not args.lr > 0 or args.dynamics_iterations < 1:
        raise _core.DrapeError("--iterations, --views and --dynamics-iterations must be positive, and so must --lr")
    if not args.garment_weight >= 0:
        raise _core.DrapeError("--garment-weight must be 0 or more")
    if not 0 <= args.rollout_share <= 1:
        raise _core.DrapeError("--rollout-share must lie in 0-1")
    rates = {k: v * args.lr for k, v in training.DEFAULT_RATES.items()}
    schedule = training.Schedule(iterations=args.iterations, views_per_step=args.views, rates=rates, seed=args.seed,
                                 pose_only=args.pose_only, garment=args.garment_weight,
                                 rollout_share=args.rollout_share)
    typed = argv_for_provenance()
    result = training.train_avatar_file(args.captures, args.out, config=args.config, schedule=schedule,
                                        dynamics=args.dynamics, dynamics_iterations=args.dynamics_iterations,
                                        train_fraction=args.train_fraction, checkpoint=args.checkpoint,
                                        resume=args.resume, extractor=args.latent_features,
                                        command="python3 -m drape " + " ".join(map(shlex.quote, typed)) if typed else "")
    print(f"wrote {args.out} (trained: {result['gaussians']} Gaussians, final loss {result['final_loss']:.4f})")
    return 0


def _evaluate_dynamics(args) -> int:
    import json
    import shlex

    from .evaluation import dynamics as ev
    from .evaluation.pictures import nearest_frames_strip
    from .evaluation.report import markdown

    if args.ablation_iterations < 0 or args.frames < 3:
        raise _core.DrapeError("--ablation-iterations must be 0 or more and --frames at least 3")
    results, methods, data, mocap_data = ev.evaluate(args.model, args.captures, args.clips, frames=args.frames,
                                         train_fraction=args.train_fraction,
                                         ablation_iterations=args.ablation_iterations,
                                         mocap_captures=args.mocap_captures)
    command = "python3 -m drape " + " ".join(shlex.quote(a) for a in (argv_for_provenance() or []))
    out_dir, stem = os.path.dirname(os.path.abspath(args.out)), os.path.splitext(os.path.basename(args.out))[0]
    os.makedirs(os.path.join(out_dir, "images"), exist_ok=True)
    strip = os.path.join("images", stem + "-nearest-frames.png")
    nearest_frames_strip(methods, data, os.path.join(out_dir, strip))
    mocap_strips = []
    if mocap_data is not None:  # the mocap captures where the model gains most and least on z_ref
        gains = [g["vs_static"] for g in results["mocap_goals"]]
        for k in dict.fromkeys([int(np.argmax(gains)), int(np.argmin(gains))]):
            name = ev._name(mocap_data.sequences[k].name)
            mocap_strips.append((name, os.path.join("images", f"{stem}-nearest-frames-{name}.png")))
            nearest_frames_strip(methods, data, os.path.join(out_dir, mocap_strips[-1][1]), mocap_data.sequences[k])
    with open(args.out, "w") as f:
        f.write(markdown(results, command, strip, mocap_strips))
    with open(os.path.splitext(args.out)[0] + ".json", "w") as f:
        json.dump(results, f, indent=1)
    print(f"wrote {args.out} and its pictures in {os.path.join(out_dir, 'images')}")
    return 0


def _evaluate_avatar(args) -> int:
    import json
    import shlex

    from .evaluation import avatar as ev

    if args.stride < 1:
        raise _core.DrapeError("--stride must be at least 1")
    results, pictures = ev.evaluate(args.avatar, args.captures, args.baseline, stride=args.stride,
                                    progress=lambda line: print(f"\r{line}", end="", flush=True))
    print()
    out_dir, stem = os.path.dirname(os.path.abspath(args.out)), os.path.splitext(os.path.basename(args.out))[0]
    os.makedirs(os.path.join(out_dir, "images"), exist_ok=True)
    strip = os.path.join("images", stem + "-strip.png")
    ev.strip(pictures, os.path.join(out_dir, strip))
    command = "python3 -m drape " + " ".join(shlex.quote(a) for a in (argv_for_provenance() or []))
    with open(args.out, "w") as f:
        f.write(ev.markdown(results, command, strip))
    with open(os.path.splitext(args.out)[0] + ".json", "w") as f:
        json.dump(results, f, indent=1)
    print(f"wrote {args.out} and {os.path.join(out_dir, strip)}")
    return 0


def describe_system() -> str:
    s = _core.system()
    lines = [f"cpu              {s['cpu'] or '(unknown)'}",
             f"paths            this CPU: {s['cpu_path']}; in use: {s['active_path']} (DRAPE_ISA lowers it)",
             f"build            -march={s['build_arch'] or '(compiler default)'}"]
    lines += [f"  {name:<28} {path}" for name, path in s["kernels"].items()]
    return "\n".join(lines)


def argv_for_provenance():
    """The command line as typed, when run as python3 -m drape."""
    return sys.argv[1:] if sys.argv and sys.argv[0].endswith(("__main__.py", "drape")) else None


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        suffixes = _output_suffixes(args)
        if suffixes:
            check_output_file(args.out, suffixes)
        if args.command in ("rollout", "bake"):
            return _rollout(args)
        if args.command == "render":
            from .render_avatar import render_command
            result = render_command(args, progress=lambda line: print(f"\r{line}", end="", flush=True))
            status = "" if result["trained"] else " (UNTRAINED avatar)"
            print(f"\nwrote {result['frames']} frames to {result['out']}" +
                  (f" and {args.animation}" if args.animation else "") + status)
            return 0
        if args.command == "batch":
            from .farm.command import batch_command
            return batch_command(args)
        if args.command == "info":
            if args.system:
                print(describe_system())
            if args.model:
                from .avatar import load
                print(load(args.model).describe())
            elif not args.system:
                raise _core.DrapeError("give an avatar file, or --system")
            return 0
        if args.command == "demo":
            from .demo import run_demo
            run_demo(args.out, model_path=args.model, stiffness=args.stiffness, damping=args.damping,
                     pose_response=args.pose_response)
            return 0
        if args.command == "bench":
            import json
            if args.what == "decoder":
                from .bench_decoder import bench_decoder
                print(json.dumps(bench_decoder(quick=args.quick, avatar=args.avatar,
                                               progress=lambda line: print(line, file=sys.stderr)), indent=2))
                return 0
            if args.what == "batch":
                from .bench_batch import bench_batch
                print(json.dumps(bench_batch(quick=args.quick, picture=args.picture,
                                             progress=lambda line: print(line, file=sys.stderr)), indent=2))
                return 0
            if args.what == "render":
                from .bench_render import bench_render
                print(json.dumps(bench_render(quick=args.quick), indent=2))
                return 0
            from .bench import bench_dynamics
            print(json.dumps(bench_dynamics(frames=args.frames, quick=args.quick), indent=2))
            return 0
        if args.command == "capture":
            from .studio.capture import capture
            from .studio.presets import settings
            chosen = settings(args.preset, cameras=args.cameras, resolution=args.resolution, samples=args.samples,
                              seconds=args.seconds)
            meta = capture(args.out, chosen, motion=args.motion, character=args.character,
                           progress=lambda line: print(f"\r{line}", end="", flush=True))
            print(f"\nwrote {args.out}: {meta['frames']} frames x {meta['cameras']} cameras in {meta['seconds_to_make']} s")
            return 0
        if args.command == "evaluate-avatar":
            return _evaluate_avatar(args)
        if args.command == "evaluate-dynamics":
            return _evaluate_dynamics(args)
        if args.command == "train-dynamics":
            return _train_dynamics(args)
        if args.command == "train-avatar":
            return _train_avatar(args)
        if args.command == "example-model":
            from .example_model import EXAMPLE_WORK, make_example_model, make_trained_example
            if not (args.trained or args.avatar or args.avatar_evaluation):
                make_example_model(args.out)
                print(f"wrote {args.out} (untrained example model)")
                return 0
            from .studio.capture import DEFAULT_CHARACTER
            if not DEFAULT_CHARACTER.exists():
                make_example_model(DEFAULT_CHARACTER)
            if args.avatar_evaluation:
                from .example_model import evaluate_avatar_example
                evaluate_avatar_example(args.out, "examples/drape-avatar.glb", args.work or "build/avatar-captures",
                                        DEFAULT_CHARACTER)
                print(f"wrote {args.out}")
                return 0
            if args.avatar:
                from .example_model import AVATAR_ITERATIONS, make_avatar_example
                make_avatar_example(args.out, args.work or "build/avatar-captures", DEFAULT_CHARACTER,
                                    iterations=args.iterations or AVATAR_ITERATIONS)
                print(f"wrote {args.out} (trained Gaussian avatar)")
                return 0
            make_trained_example(args.out, args.work or EXAMPLE_WORK, DEFAULT_CHARACTER)
            print(f"wrote {args.out} (trained example model)")
            return 0
    except (_core.DrapeError, OSError) as e:
        print(f"drape: error: {e}", file=sys.stderr)
        return 1
    except MemoryError:
        print("drape: error: out of memory (the input is too large for this machine)", file=sys.stderr)
        return 1
    except Exception as e:  # a bug in Drape: still one line, with a way to see the traceback
        if os.environ.get("DRAPE_DEBUG"):
            raise
        print(f"drape: internal error: {type(e).__name__}: {e} (set DRAPE_DEBUG=1 for the traceback)", file=sys.stderr)
        return 1
    return 2
