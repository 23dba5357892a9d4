"""The studio's motion library: rebuilt exactly from its name, its capture noise still the fit
to the CMU clips, its walks kept where the studio's cameras see them."""
import numpy as np
import pytest

import drape
from drape import _core, motion_library, procedural
from drape.motion import joint_groups, pose_features

from conftest import MOCAP


def test_a_library_motion_is_rebuilt_exactly_from_its_name():
    a, b = motion_library.make("medley_03"), motion_library.make("medley_03")
    np.testing.assert_array_equal(a.rotations, b.rotations)
    np.testing.assert_array_equal(a.translations, b.translations)
    assert not np.array_equal(a.rotations[:500], motion_library.make("medley_04").rotations[:500])
    assert a.joint_names == procedural.JOINT_NAMES and abs(a.frame_time - 1 / 30) < 1e-12
    with pytest.raises(_core.DrapeError, match="unknown library motion 'medley_99'; known: medley_00"):
        motion_library.make("medley_99")


def test_the_default_motions_are_what_they_were_before_the_gait_learned_to_run():
    # The gait's new run and cadence curves default to the old walk: the shipped captures and
    # models were made from these numbers (a few values of walk_turn_stop, pinned).
    m = procedural.walk_turn_stop()
    assert len(m.rotations) == 391
    np.testing.assert_allclose(m.rotations[100, procedural.JOINT_NAMES.index("upper_leg.L")],
                               [0.97485, 0.22286, 0.0, 0.0], atol=1e-5)
    np.testing.assert_allclose(m.translations[200, 0], [3.23881, 0.96974, 3.63464], atol=1e-4)


def test_every_library_motion_stays_in_the_arena_and_moves():
    for name in motion_library.MEDLEYS:
        m = motion_library.make(name)
        path = m.translations[:, 0, [0, 2]]
        assert np.hypot(*path.T).max() < motion_library.ARENA + 1.2, name  # the ring stands at 3.5 m
        assert len(m.rotations) >= 20 * 30
        assert np.isfinite(m.rotations).all() and np.allclose(np.linalg.norm(m.rotations, axis=-1), 1, atol=1e-5)
        kinds = {s.kind for s in motion_library.medley(motion_library.MEDLEYS[name])}
        assert kinds & {"walk", "run"} and kinds & {"turn", "stand"}, (name, kinds)


@pytest.mark.skipif(len(MOCAP) < 8, reason="../shared/data/mocap is missing")
def test_the_capture_noise_is_still_the_fit_to_the_cmu_clips():
    reference = np.concatenate([pose_features(m, joint_groups(m.joint_names), fps=30.0)
                                for m in (drape.read_bvh(p) for p in MOCAP)])
    fitted = motion_library.fit_noise(reference)
    for group, value in motion_library.NOISE.items():
        assert fitted[group] == pytest.approx(value, rel=0.02), group
    # And with it the library's jerk matches real capture's, frame by frame and group by group.
    library = np.concatenate([pose_features(motion_library.make(n), "drape", fps=30.0) for n in motion_library.MEDLEYS])
    ratio = motion_library.group_medians(library, 3) / motion_library.group_medians(reference, 3)
    assert np.all(np.abs(ratio - 1) < 0.05), ratio
    # Without the noise (the posture changes kept) the jerk is an eighth of what capture has.
    quiet = {g: 0.0 for g in motion_library.NOISE}
    clean = np.concatenate([pose_features(motion_library.perform(motion_library.medley(s), noise_seed=1000 + s,
                                                                 noise=quiet), "drape", fps=30.0)
                            for s in motion_library.MEDLEYS.values()])
    assert np.median(motion_library.group_medians(clean, 3)) < 0.15 * np.median(motion_library.group_medians(reference, 3))


def test_the_studio_names_the_library_when_a_motion_is_unknown(tmp_path):
    from drape.studio.capture import capture
    from drape.studio.presets import settings
    with pytest.raises(_core.DrapeError, match="nor one of the library's \\(medley_00"):
        capture(tmp_path / "c", settings("tiny"), motion="medley_x")
