"""docs/motion-library.md and its plot: the motion library's pose features against the CMU
clips' (the test set, measured, never trained on) and Drape's three default motions.

    .venv/bin/python docs/make_motion_library.py ../shared/data/mocap
"""
import sys
from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import drape  # noqa: E402
from drape import motion_library, procedural  # noqa: E402
from drape.motion import joint_groups, pose_features  # noqa: E402

HERE = Path(__file__).resolve().parent
COMMAND = "`.venv/bin/python docs/make_motion_library.py ../shared/data/mocap`"


def main(mocap: str) -> None:
    clips = sorted(Path(mocap).glob("cmu_*.bvh"))
    if not clips:
        raise SystemExit(f"no cmu_*.bvh in {mocap}")
    cmu = np.concatenate([pose_features(m, joint_groups(m.joint_names), fps=30.0)
                          for m in (drape.read_bvh(p) for p in clips)])
    library = np.concatenate([pose_features(m, joint_groups(m.joint_names), fps=30.0)
                              for m in (motion_library.make(n) for n in motion_library.LIBRARY)])
    defaults = np.concatenate([pose_features(procedural.make(n), "drape", fps=30.0) for n in procedural.MOTIONS])
    sets = [("CMU clips (test set)", cmu), ("motion library", library), ("default motions", defaults)]

    fig, axes = plt.subplots(1, 4, figsize=(14, 3.2))
    for k, (ax, label) in enumerate(zip(axes, motion_library.KIND_NAMES)):
        values = [np.abs(f[:, :84].reshape(len(f), 14, 6)[:, :, k]).ravel() for _, f in sets]
        top = np.percentile(values[0], 99.5)
        bins = np.linspace(0, top, 60)
        for (name, _), v, colour in zip(sets, values, ("black", "tab:orange", "tab:blue")):
            ax.hist(np.clip(v, 0, top), bins=bins, density=True, histtype="step", color=colour, label=name, lw=1.4)
        ax.set_title(f"{label} per group", fontsize=10)
        ax.set_yscale("log")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    (HERE / "images").mkdir(exist_ok=True)
    fig.savefig(HERE / "images" / "motion-library-features.png", dpi=110)

    units = ("rad", "rad/s", "rad/s²", "rad/s³")
    rows = []
    for k, (kind, unit) in enumerate(zip(motion_library.KIND_NAMES, units)):
        for name, f in sets:
            p = motion_library.percentiles(f)[k]
            cell = kind.replace("|", "\\|")  # a bare | would end the table's cell
            rows.append(f"| {cell} ({unit}) | {name} | {p[0]:.2f} | {p[1]:.2f} | {p[2]:.2f} |")
    frames = {name: len(f) for name, f in sets}
    seconds = {n: len(motion_library.make(n).rotations) / 30.0 for n in motion_library.RIG_CLIPS}
    cmu_p = motion_library.percentiles(cmu)
    text = f"""# The motion library

Command: {COMMAND} (writes this page and its plot).

The studio's motion library (`python/drape/motion_library.py`) is what the trained example's
dynamics learn from besides Drape's three default motions: the animations that ship inside two
of the shared rigs, played one after another and retargeted onto the character by the studio
(`mannequiny_clips`: all ten of mannequiny's clips, idle, run, fight, jump and a dash out and
back, {seconds['mannequiny_clips']:.0f} s; `cesium_walk`: CesiumMan's walk cycle, {seconds['cesium_walk']:.0f} s; read from
../shared/data/rigs, CC-BY 4.0, never copied here), and
eight medleys of about 20 s (`medley_00` … `medley_07`, each rebuilt exactly from its seed), drawn as sequences of stands,
walks (0.6–1.6 m/s), runs (2.0–3.2 m/s), turns on the spot (90°–450°), marches and held poses,
with transitions that are abrupt or gentle (0.15–0.8 s). Walks and runs steer back towards the
middle beyond {motion_library.ARENA} m, so the studio's cameras (3.5 m away) keep them.

On top of the medleys' gait come two things real capture has and the bare gait lacks (the
game clips, keyed by hand, get the capture noise too):

- **slow posture changes** (gestures, a bent knee, a lean: per joint a smooth random rotation
  over about {motion_library.GESTURE_SECONDS} s, {motion_library.GESTURE['arm']} rad per axis for arms);
- **capture noise**: white per joint and frame, its size per joint group fitted so that the
  library's median jerk equals the CMU clips' (`fit_noise`; the test
  `test_the_capture_noise_is_still_the_fit_to_the_cmu_clips` holds the constants to the fit),
  its envelope wandering over about a second (real capture is noisy in bursts). At 30 fps the
  jerk of real capture is mostly this noise: without it the library's is an eighth of CMU's.

The CMU clips are the dynamics' test set: their features are measured here, and nothing is
trained on them.

## Pose features, per joint group

Percentiles over frames and groups of each group's mean magnitudes ({frames['CMU clips (test set)']:,} CMU
frames at 30 fps, {frames['motion library']:,} library frames, {frames['default motions']:,} frames of the default
motions; in the plot, values past CMU's 99.5th percentile fall in the last bin):

| feature | motions | median | 90 % | 99 % |
|---|---|---|---|---|
""" + "\n".join(rows) + f"""

![Pose-feature distributions: CMU, the library, the default motions](images/motion-library-features.png)

Against the default motions, the library's features cover what CMU's do: the default motions
stand still much of the time and move smoothly, so their median angular acceleration and jerk
are near zero, where CMU's are {cmu_p[2][0]:.0f} rad/s² and {cmu_p[3][0]:.0f} rad/s³. The library's angular speeds still
fall a little short of CMU's (dances, leaps and hops turn limbs faster than a run or a kick).
"""
    (HERE / "motion-library.md").write_text(text)
    print(f"wrote {HERE / 'motion-library.md'}")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else str(HERE.parent.parent / "shared" / "data" / "mocap"))
