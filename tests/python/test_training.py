"""Latent extraction and dynamics training on a tiny capture: the mechanics (the curriculum,
the latent space in the model file, a trained model the core rolls out), not the quality."""
import subprocess
import sys

import numpy as np
import pytest

import drape
from drape import latents
from drape.dataset import load_capture
from drape.training import dynamics as training


@pytest.fixture(scope="module")
def capture(tmp_path_factory):
    out = tmp_path_factory.mktemp("train") / "capture"
    r = subprocess.run([sys.executable, "-m", "drape", "capture", "--preset", "tiny", "--cameras", "1", "--resolution",
                        "64", "--out", str(out)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    return out


@pytest.fixture(scope="module")
def mocap_capture(tmp_path_factory):
    """The character performing a short CMU clip (cross-driving with the garment's truth)."""
    from conftest import MOCAP
    clip = next(p for p in MOCAP if "16_27" in p.name)
    out = tmp_path_factory.mktemp("train") / "mocap"
    r = subprocess.run([sys.executable, "-m", "drape", "capture", "--preset", "tiny", "--cameras", "1", "--resolution",
                        "64", "--motion", str(clip), "--out", str(out)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    return out


def test_the_curriculum_runs_from_4_to_50_steps_and_0_9_to_0_02():
    c = training.Curriculum(iterations=100)
    assert c.at(0) == (4, pytest.approx(0.9)) and c.at(99) == (50, pytest.approx(0.02))
    horizons = [c.at(i)[0] for i in range(100)]
    assert horizons == sorted(horizons)


def test_latents_are_centred_and_scaled_together_over_the_training_frames(capture):
    c = load_capture(capture)
    f = latents.features(c)
    assert f.shape == (c.frames, 2 * 32 * 32)
    space = latents.fit(f[:50], latent_dim=128)
    z = latents.encode(space, f[:50])
    assert z.shape[1] == min(128, 49)  # 50 frames span at most 49 components
    np.testing.assert_allclose(z.mean(0), 0, atol=1e-3)
    np.testing.assert_allclose((z ** 2).mean(), 1, rtol=1e-3)  # one mean square of 1 per dimension
    spread = z.std(0)  # the components keep their relative spread, in PCA's order
    assert np.all(np.diff(spread) <= 1e-4) and spread[0] > 3 * spread[-1]
    np.testing.assert_allclose(np.asarray(space.latent_std), space.latent_std[0])
    with pytest.raises(drape.DrapeError, match="unknown feature extractor"):
        latents.features(c, extractor_name="sapiens")


def test_garment_shape_features_do_not_change_where_the_character_stands_or_faces(capture):
    c = load_capture(capture)
    f = latents.features(c, extractor_name="garment_shape")
    assert f.shape == (c.frames, c.garment_vertices.shape[1] * 3) and np.isfinite(f).all()
    # The whole performance turned 70 degrees about +Y and moved: the root's rotation, the
    # joints and the garment alike.
    a = np.radians(70.0)
    turn = np.array([np.cos(a / 2), 0.0, np.sin(a / 2), 0.0])
    rot = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    shift = np.array([2.0, 0.3, -1.0])
    moved = load_capture(capture)
    poses = moved._poses
    root = int(np.flatnonzero(poses["parents"] < 0)[0])
    poses["rotations"] = poses["rotations"].copy()
    poses["rotations"][:, root] = drape._core.quat_multiply(np.broadcast_to(turn, (c.frames, 4)).copy(),
                                                            poses["rotations"][:, root])
    poses["joint_positions"] = poses["joint_positions"] @ rot.T + shift
    moved.garment_vertices = c.garment_vertices @ rot.T + shift
    np.testing.assert_allclose(latents.features(moved, extractor_name="garment_shape"), f, atol=1e-4)
    assert not np.allclose(f[0], f[-1], atol=1e-3)  # and it follows the garment's own motion


def test_training_exports_a_trained_model_with_its_latent_space(capture, tmp_path):
    out = tmp_path / "trained.glb"
    r = subprocess.run([sys.executable, "-m", "drape", "train-dynamics", str(capture), "--out", str(out),
                        "--iterations", "30", "--batch", "8"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    model = drape.load(out)
    assert model.trained and str(capture) in model.provenance.trained_on
    assert "train-dynamics" in model.provenance.command
    assert model.dynamics.core.bf16_weights  # the trainer rounds them, for the fast rollout
    # The trained ranges: the pose force's per dimension, and the latent's radius about z_ref,
    # 1.25 times the farthest training latent (the first 70 % of the capture trains).
    dyn = model.dynamics.core
    assert dyn.limits_pose_force and (dyn.tensors()["pose_force_range"] > 0).all()
    data = training.load_training_data([capture], space=drape._core.read_avatar(str(out)).latents)
    s = data.sequences[0]
    farthest = np.linalg.norm(s.latents[: s.split] - dyn.tensors()["z_ref"], axis=1).max()
    assert dyn.latent_radius == pytest.approx(1.25 * farthest, rel=1e-5)
    core = drape._core.read_avatar(str(out))
    d = model.dynamics.latent_dim
    assert core.latents.extractor == "masked_crop" and core.latents.projection.shape[0] == d
    # z_ref is the first training frame's latent; the bank holds every training latent.
    data = training.load_training_data([capture])
    np.testing.assert_allclose(model.dynamics.z_ref, data.sequences[0].latents[0], atol=1e-6)
    assert model.dynamics.bank_size == data.sequences[0].split
    # The rig came along, and the core rolls the trained model out on real mocap.
    assert model.rig is not None and "hips" in model.rig.joint_names
    from conftest import MOCAP
    z = model.dynamics.rollout(drape.read_bvh(MOCAP[0])).z
    assert z.shape[1] == d and np.isfinite(z).all()


def test_the_evaluation_reports_every_section(capture, mocap_capture, tmp_path):
    model = tmp_path / "m.glb"
    r = subprocess.run([sys.executable, "-m", "drape", "train-dynamics", str(capture), "--out", str(model),
                        "--iterations", "10", "--batch", "4"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    from conftest import MOCAP
    out = tmp_path / "eval.md"
    r = subprocess.run([sys.executable, "-m", "drape", "evaluate-dynamics", str(model), str(capture), "--clips",
                        str(MOCAP[0]), "--frames", "500", "--ablation-iterations", "5", "--mocap-captures",
                        str(mocap_capture), "--out", str(out)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    text = out.read_text()
    for section in ("## Held-out motion", "## Stability", "## Cross-driving with CMU mocap", "## Gains",
                    "Command: `python3 -m drape evaluate-dynamics", "(c) pose-window regressor",
                    "(f) acceleration, no spring-damper", "(a') full model, the paper's update",
                    "## Cross-driving with ground truth", "first latent held", "Goals for (a) full model",
                    "| mean training latent |", "vs mean training latent"):
        assert section in text, section
    import json
    results = json.loads(out.with_suffix(".json").read_text())
    assert len(results["methods"]) == 6 and len(results["cross_driving"]) == 1
    assert [r["rollouts"] for r in results["stability"]] == [30, 30, 1, 1, 1, 1]
    # Cross-driving with the truth: the whole mocap capture, every method and both baselines,
    # and the goals judged from those figures.
    (row,), (goal,) = results["mocap"], results["mocap_goals"]
    assert row["frames"] == 61 and len(row["mse"]) == 9 and row["mse"]["(b) static z_ref"] > 0
    assert goal["vs_static"] == pytest.approx(1 - row["mse"]["(a) full model"] / row["mse"]["(b) static z_ref"])
    assert goal["vs_mean"] == pytest.approx(1 - row["mse"]["(a) full model"] / row["mse"]["mean training latent"])
    assert goal["max_norm_ratio"] == pytest.approx(row["max_norm_z"]["(a) full model"] / results["training_max_norm_z"])
    assert isinstance(goal["met"], bool)
    from PIL import Image
    strip = Image.open(tmp_path / "images" / "eval-nearest-frames.png")
    assert strip.height > 7 * 64  # the truth and six methods, a frame high each
    # And the mocap capture's own strip (the best and the worst capture: here the one).
    assert Image.open(tmp_path / "images" / "eval-nearest-frames-mocap.png").size == strip.size
    assert "![nearest training frames, mocap](images/eval-nearest-frames-mocap.png)" in text


def test_the_ablations_step_as_their_names_say():
    import torch
    from drape.models import ablations
    f = torch.zeros(2, 96)
    z, v = torch.randn(2, 8), torch.randn(2, 8)
    for kind, expected in (("direct", torch.zeros(2, 8)), ("velocity", z), ("acceleration", z + v)):
        m = ablations.Recurrent(kind, 8, width=16)
        torch.nn.init.zeros_(m.net.out.weight)  # h = 0
        z1, v1 = m.step(f, z, v)
        torch.testing.assert_close(z1, expected)
        torch.testing.assert_close(v1, z1 - z)
    w = ablations.Window(8, window=3, width=16)
    features = torch.arange(5.0)[None, :, None].expand(1, 5, 96)
    x = w.windows(features)  # frame t sees frames t-2, t-1, t (the first repeated before the start)
    assert x.shape == (1, 5, 3 * 96)
    torch.testing.assert_close(x[0, 0, ::96], torch.tensor([0.0, 0.0, 0.0]))
    torch.testing.assert_close(x[0, 4, ::96], torch.tensor([2.0, 3.0, 4.0]))


def test_settling_counts_the_frames_until_the_latent_stays_in_its_band():
    from drape.evaluation.dynamics import settling_frames, stop_frame
    features = np.zeros((100, 96), np.float32)
    features[:40, 1] = 3.0  # group 0 turns at 3 rad/s until frame 40
    assert 40 <= stop_frame(features) <= 44  # within half the 9-frame window it averages over
    rng = np.random.default_rng(0)
    features[40:, 1:84:6] = rng.uniform(0.0, 0.8, (60, 14))  # a standing performer's fidgets and noise
    assert 40 <= stop_frame(features) <= 44
    features[-5:, 1] = 3.0
    assert stop_frame(features) is None  # still moving at the end
    t = np.arange(100)
    z = np.zeros((100, 4))
    z[:, 0] = np.where(t < 40, 1.0, np.exp(-(t - 40) / 5.0))  # decays from 1 after the stop
    # Within 0.1 of its end once exp(-k / 5) < 0.1, about 11.5 frames in; the running mean adds a little.
    assert 11 <= settling_frames(z, np.zeros(4), 40, 0.1) <= 14
    assert settling_frames(np.zeros((100, 4)), np.zeros(4), 40, 0.1) == 0
