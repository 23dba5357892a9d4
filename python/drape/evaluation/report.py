"""The markdown of docs/dynamics-evaluation.md, from evaluation.dynamics.evaluate()'s figures."""
from __future__ import annotations

from ..gains import HELP as GAIN_HELP
from .dynamics import FIRST, FULL, HELD, MEAN, STATIC, _name


def _num(x, digits=4):
    return "diverged" if x is None or x != x or x == float("inf") else f"{x:.{digits}f}"


def _table(header, rows):
    return ["| " + " | ".join(header) + " |", "|" + "---|" * len(header), *("| " + " | ".join(r) + " |" for r in rows)]


def markdown(results: dict, command: str, strip: str | None = None, mocap_strips=()) -> str:
    """`mocap_strips`: (capture name, picture path) of the mocap captures' nearest-frame strips."""
    held = results["held_out"]
    captures = [_name(r["capture"]) for r in held]
    methods = results["methods"]
    lines = ["# Latent dynamics evaluation", "",
             f"Command: `{command}`. Model: `{results['model']}` ({results['provenance']}).", "",
             "Every figure below comes from that one command. (a) is the model file; the others are trained by the "
             f"command on the same training parts ({results['ablation_iterations']} iterations of the same curriculum; "
             "the pose-window regressor by plain regression): (a') the same spring-damper model with the paper's "
             "update instead of the implicit spring and damper, (c) a latent regressed from the last 10 frames of "
             "pose features with no state, (d) direct prediction of z_t, (e) velocity prediction, (f) acceleration "
             "without the spring and damper (models/ablations.py). (b) is z_ref at every frame; the last training "
             "latent held is the harder constant baseline on captures that end where training ended. The mean training "
             "latent (the latent bank's) is the constant with the least MSE over the training frames: where a method "
             "that cannot tell what the garment does ends up.", ""]
    lines += ["## Held-out motion", "",
              "Free rollouts over each capture's held-out part (its last 30 %: a move unlike the training part's, "
              "then a held pose), started from the true state there, against the extracted latents. Part of every "
              "error no method can remove: the frontal view sees which way the character faces, which the pose "
              "features leave out by design (they must not depend on it), so mid-turn frames are a guess for all.", "",
              "Latent MSE (lower is better):", ""]
    order = methods + [STATIC, HELD] + ([MEAN] if MEAN in held[0]["mse"] else [])
    lines += _table(["method", *captures, "mean"],
                    [[m, *(_num(r["mse"][m]) for r in held),
                      _num(sum(r["mse"][m] for r in held) / len(held))] for m in order])
    lines += ["", "Jitter, the mean norm of the latent's second difference (the extracted latents' own is the "
              "noise of the image features' trailing components):", ""]
    lines += _table(["method", *captures],
                    [[m, *(_num(r["jitter"][m]) for r in held)] for m in methods + ["extracted"]])
    settled = [r for r in held if "settling" in r]
    if settled:
        lines += ["", f"Settling: frames after the held pose begins until |z − z_ref| (5-frame mean) stays within "
                  "10 % of the extracted latents' largest excursion there, of where it ends; the extracted latents' "
                  "own figure is what the garment did.", ""]
        lines += _table(["method", *(f"{_name(r['capture'])} ({r['settling']['hold_frames']} held)" for r in settled)],
                        [[m, *("diverged" if r["settling"][m] is None else str(r["settling"][m]) for r in settled)]
                         for m in methods + ["extracted"]])
    if strip:
        lines += ["", f"![nearest training frames]({strip})", "",
                  "Frontal frames of the held-out part (top) and, for the latents each method rolled out, the "
                  "training frame whose latent is nearest: what a decoder that had only seen training would show."]
    lines += ["", "## Stability", "",
              f"Max |z| over rollouts of {results['stability'][0]['frames']:,} frames on the captures' motions looped, "
              "from z_ref; for the spring-damper models every combination of stiffness, damping and pose gains in "
              "{0, 2, 4} and three beyond (stiffness 10; damping 0; stiffness 10 with damping 0 and pose 4), 30 "
              "rollouts, the others at their only setting. With the spring gain at 0 nothing pulls z back, so it "
              "drifts with the pose force by design (and with the damping at 0 as well, runs away); the last column "
              "leaves those out. What each gain does, as the add-on's tooltips and the CLI's help say it "
              "(python/drape/gains.py):", "",
              *(f"- **{name.replace('_', ' ')}**: {text}" for name, text in GAIN_HELP.items()), ""]
    lines += _table(["method", "rollouts", "diverged", "max \\|z\\|", "max \\|z\\|, spring on"],
                    [[r["method"], str(r["rollouts"]), str(r["diverged"]), f"{r['max_norm_z']:.3g}",
                      f"{r['max_norm_z_spring_on']:.3g}"] for r in results["stability"]])
    lines += ["", "## Cross-driving with CMU mocap", "",
              "Each method driven from z_ref by the CMU clips (real mocap nobody here made), at the default gains: "
              "max |z| / jitter.", ""]
    lines += _table(["clip", "frames", *methods],
                    [[_name(r["clip"]), str(r["frames"]),
                      *("diverged" if r[m] is None else f"{r[m]['max_norm_z']:.1f} / {r[m]['jitter']:.3f}"
                        for m in methods)] for r in results["cross_driving"]])
    if "mocap" in results:
        lines += _mocap(results, methods, mocap_strips)
    g = results["gains"]
    yes = lambda a, b: "yes" if b < a else "no"
    lines += ["", f"## Gains (paper §4.2), on {FULL}", ""]
    lines += _table(["gain", "measure", "x0.5", "x2", "as the paper says?"], [
        ["spring", "mean \\|z − z_ref\\|", f"{g['spring']['x0.5']:.3f}", f"{g['spring']['x2']:.3f}",
         yes(g['spring']['x0.5'], g['spring']['x2'])],
        ["damping", "mean \\|v\\|", f"{g['damping']['x0.5']:.4f}", f"{g['damping']['x2']:.4f}",
         yes(g['damping']['x0.5'], g['damping']['x2'])],
        ["pose", "frames to half the peak response", f"{g['pose']['x0.5']:.1f}", f"{g['pose']['x2']:.1f}",
         yes(g['pose']['x0.5'], g['pose']['x2'])]])
    return "\n".join(lines) + "\n"


def _mocap(results: dict, methods: list, strips) -> list:
    rows, goals = results["mocap"], results["mocap_goals"]
    names = [_name(r["capture"]) for r in rows]
    pct = lambda x: "–" if x is None else f"{100 * x:+.0f} %"
    lines = ["", "## Cross-driving with ground truth: the character performing CMU mocap", "",
             "The studio captured Drape's character in its skirt performing each CMU clip, so the garment's truth "
             "is known there: its extracted latents. None of these captures trained anything. Each method rolls out "
             "freely over the whole capture from its first frame (the cloth at rest after the studio's preroll), "
             "beside z_ref and that first latent held.", "", "Latent MSE (lower is better):", ""]
    order = methods + [STATIC, FIRST] + ([MEAN] if MEAN in rows[0]["mse"] else [])
    lines += _table(["method", *names, "mean"],
                    [[m, *(_num(r["mse"][m]) for r in rows), _num(sum(r["mse"][m] for r in rows) / len(rows))]
                     for m in order])
    lines += ["", "Jitter (mean norm of the second difference):", ""]
    lines += _table(["method", *names], [[m, *(_num(r["jitter"][m]) for r in rows)] for m in methods + ["extracted"]])
    lines += ["", f"Max |z| (the training latents' largest is {results['training_max_norm_z']:.2f}):", ""]
    lines += _table(["method", *names],
                    [[m, *(f"{r['max_norm_z'][m]:.1f}" for r in rows)] for m in methods + ["extracted"]])
    settled = [r for r in rows if "settling" in r]
    if settled:
        lines += ["", "Settling after the clip's last move (frames, as above):", ""]
        lines += _table(["method", *(f"{_name(r['capture'])} ({r['settling']['hold_frames']} held)" for r in settled)],
                        [[m, *("diverged" if r["settling"][m] is None else str(r["settling"][m]) for r in settled)]
                         for m in methods + ["extracted"]])
    lines += ["", f"Goals for {FULL}: latent MSE at least 20 % below (b) static z_ref and (c) the pose-window "
              "regressor, no worse than (d) direct z_t, max |z| within 1.25× the training latents' largest, "
              "settling within ±30 % of the garment's own (where the clip ends held).", ""]
    lines += _table(["capture", "vs (b)", "vs (c)", "vs (d)", "max \\|z\\| / training", "settling / garment", "met",
                     "vs mean training latent"],
                    [[_name(g["capture"]), pct(g["vs_static"]), pct(g["vs_window"]), pct(g["vs_direct"]),
                      f"{g['max_norm_ratio']:.2f}", "–" if g["settling_ratio"] is None else f"{g['settling_ratio']:.2f}",
                      "yes" if g["met"] else "**no**", pct(g["vs_mean"])] for g in goals])
    for name, picture in strips:
        lines += ["", f"![nearest training frames, {name}]({picture})", "",
                  f"{name}, the whole capture (top) and, for the latents each method rolled out from its first "
                  "frame, the training frame whose latent is nearest."]
    if strips:
        lines += ["", "The two captures shown are those where the full model gains most and least on z_ref."]
    lines += ["", "The last column is not one of the goals: it measures what the model knows of the garment beyond "
              "the latents' average. Near 0 %, its rollouts stay about that average (the strips' nearest frames show "
              "it), and the gains on z_ref come from z_ref being one particular frame."]
    return lines
