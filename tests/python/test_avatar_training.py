"""Training the Gaussian avatar on a tiny capture and rendering it from the command line: the
mechanics (gradients that fit, checkpoints, the file, the commands and their errors), not the
quality (docs/avatar-evaluation.md measures that)."""
import json
import subprocess
import sys

import numpy as np
import pytest
import torch

from drape import _core, procedural, write_bvh
from drape.avatar import load
from drape.training import avatar as training
from drape.training import dynamics as dynamics_training


def drape(*args, timeout=900):
    return subprocess.run([sys.executable, "-m", "drape", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout)


@pytest.fixture(scope="module")
def capture(tmp_path_factory):
    out = tmp_path_factory.mktemp("avatar") / "capture"
    r = drape("capture", "--preset", "tiny", "--cameras", "2", "--resolution", "64", "--out", out,
              timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    return out


@pytest.fixture(scope="module")
def data(capture):
    return training.prepare(dynamics_training.load_training_data([capture]))


@pytest.fixture(scope="module")
def trained(capture, tmp_path_factory):
    out = tmp_path_factory.mktemp("trained") / "avatar.glb"
    r = drape("train-avatar", capture, "--out", out, "--config", "tiny", "--iterations", "30",
              "--dynamics-iterations", "20")
    assert r.returncode == 0, r.stderr[-2000:]
    assert "ETA" in r.stdout and "wrote" in r.stdout
    return out


def test_overfitting_one_view_reaches_a_high_psnr(data):
    """Gradients through the renderer, skinning and the decoder must be right for this to fit."""
    torch.manual_seed(0)
    config = training.decoder_config("tiny", len(data.rig.joint_names), data.latents[0].shape[1])
    model = training.init_avatar(config, data.rig)
    opt = training._optimizer(model, {k: 3 * v for k, v in training.DEFAULT_RATES.items()})
    camera = data.captures[0].training_cameras[0]
    schedule = training.Schedule()
    scores = []
    for it in range(250):
        opt.zero_grad()
        loss, rgb, target = training.view_loss(model, data, 0, 5, camera, schedule)
        loss.backward()
        opt.step()
        if it in (0, 249):
            scores.append(training.psnr(rgb, target, data.target(0, 5, camera)[1]))
    assert scores[1] > scores[0] + 6 and scores[1] > 24, scores


def test_the_garment_term_holds_each_skirt_gaussian_to_its_point_on_the_skirt(data):
    texels = np.asarray(_core.uv_anchors(data.rig.meshes[0], 32).texels)
    skirt, vertices, weights = training.garment_correspondence(texels, 32)
    np.testing.assert_allclose(weights.sum(1), 1, atol=1e-6)
    # at rest the simulated skirt is the proxy: each Gaussian's point is its own anchor
    from drape.studio.garment import RINGS, SEGMENTS
    proxy = np.asarray(data.rig.meshes[0].positions)[-RINGS * (SEGMENTS + 1):].reshape(RINGS, SEGMENTS + 1, 3)
    rest = proxy[:, :SEGMENTS].reshape(-1, 3)
    anchors = np.asarray(_core.uv_anchors(data.rig.meshes[0], 32).points)[skirt]
    on_skirt = (weights[..., None] * rest[vertices]).sum(1)
    assert len(skirt) > 100 and np.linalg.norm(on_skirt - anchors, axis=1).max() < 0.01
    config = training.decoder_config("tiny", len(data.rig.joint_names), data.latents[0].shape[1])
    model = training.init_avatar(config, data.rig)
    view = data.training_views()[5]
    plain, _, _ = training.view_loss(model, data, *view, training.Schedule())
    held, _, _ = training.view_loss(model, data, *view, training.Schedule(garment=1.0))
    assert 0 < float((held - plain).detach()) < 0.5  # metres: the untrained skirt sits near, not on, the simulated one
    held.backward()
    assert model.decoder.head.weight.grad.abs().sum() > 0


def test_train_avatar_writes_a_trained_file_that_renders(trained, tmp_path):
    avatar = load(trained)
    assert avatar.trained and avatar.gaussian_model.trained and avatar.dynamics is not None
    assert avatar.latents is not None
    info = drape("info", trained)
    assert info.returncode == 0 and "gaussians" in info.stdout and "UNTRAINED" not in info.stdout
    motion = tmp_path / "walk.bvh"
    write_bvh(motion, procedural.walk_turn_stop())
    frames = tmp_path / "frames"
    r = drape("render", trained, motion, "--out", frames, "--resolution", "48x40", "--camera", "orbit",
              "--animation", tmp_path / "walk.gif")
    assert r.returncode == 0, r.stderr
    pngs = sorted(frames.glob("frame_*.png"))
    assert len(pngs) == 391 and (tmp_path / "walk.gif").stat().st_size > 0
    from PIL import Image
    with Image.open(pngs[100]) as im:
        assert im.size == (48, 40) and np.asarray(im)[..., 3].max() > 0  # the avatar is in view


def test_the_rollouts_trained_on_are_those_the_core_gives_an_artist(trained, capture, tmp_path):
    """--rollout-share conditions views on the dynamics' rollout: it must be the core's, from rest."""
    from drape.dataset import load_capture
    from drape.models import dynamics as dynamics_model
    avatar = load(trained)
    data = dynamics_training.load_training_data([capture], space=avatar.latents)
    prepared = training.prepare(data, dynamics_model.load(trained))
    rolled = prepared.rolled[0]
    core = avatar.dynamics.rollout(load_capture(capture).motion).z[: len(rolled)]
    assert rolled.shape == data.sequences[0].latents.shape
    np.testing.assert_allclose(rolled, core, rtol=1e-4, atol=1e-4 * np.abs(core).max())
    assert not np.allclose(rolled, data.sequences[0].latents, atol=1e-3)  # not the extracted z*
    config = training.decoder_config("tiny", len(prepared.rig.joint_names), rolled.shape[1])
    schedule = training.Schedule(iterations=2, rollout_share=1.0)
    _, history = training.train(prepared, config, schedule, progress=lambda _: None)
    assert len(history) == 2 and np.isfinite(history).all()
    with pytest.raises(_core.DrapeError, match="needs the dynamics' rollouts"):
        training.train(training.prepare(data), config, schedule, progress=lambda _: None)
    never = tmp_path / "never.glb"
    with pytest.raises(_core.DrapeError, match="pose-only"):
        training.train_avatar_file([str(capture)], str(never), config="tiny", dynamics=str(trained),
                                   schedule=training.Schedule(iterations=1, pose_only=True, rollout_share=0.5))
    with pytest.raises(_core.DrapeError, match="holds masked_crop latents, not garment_shape"):
        training.train_avatar_file([str(capture)], str(never), config="tiny", dynamics=str(trained),
                                   extractor="garment_shape")
    r = drape("train-avatar", capture, "--out", never, "--rollout-share", "2")
    assert r.returncode == 1 and "--rollout-share must lie in 0-1" in r.stderr
    assert not never.exists()


def test_render_takes_baked_latents_and_a_camera_file(trained, capture, tmp_path):
    motion = tmp_path / "spin.bvh"
    write_bvh(motion, procedural.spin_stop())
    latent_dim = json.loads(load(trained).gaussian_model.config_json)["latent_dim"]
    z = np.zeros((400, latent_dim), np.float32)
    np.savez(tmp_path / "bake.npz", z=z)
    r = drape("render", trained, motion, "--out", tmp_path / "f", "--latents", tmp_path / "bake.npz", "--camera",
              capture / "cameras.json", "--format", "exr")
    assert r.returncode == 0, r.stderr
    assert len(list((tmp_path / "f").glob("*.exr"))) == 331


def test_evaluate_avatar_writes_the_report_the_figures_and_the_strip(trained, capture, tmp_path):
    # the trained avatar doubles as the baseline: this is about the command, not the figures
    r = drape("evaluate-avatar", trained, capture, "--baseline", trained, "--out", tmp_path / "eval.md",
              "--stride", "60")
    assert r.returncode == 0, r.stderr[-2000:]
    report = (tmp_path / "eval.md").read_text()
    assert "| PSNR body |" in report and report.count("| (iv) pose-only decoder |") >= 1
    figures = json.loads((tmp_path / "eval.json").read_text())["captures"][0]["figures"]
    for per in figures.values():
        for method in per.values():
            assert set(method) == {"mask", "garment", "body"}
            assert 5 < method["mask"]["psnr"] < 60
    assert (tmp_path / "images" / "eval-strip.png").stat().st_size > 10000


def test_render_errors_are_one_line(trained, example_path, tmp_path):
    motion = tmp_path / "walk.bvh"
    write_bvh(motion, procedural.walk_turn_stop())
    (tmp_path / "cam.json").write_text('{"K": [[1, 0], [0, 1]]}')
    np.save(tmp_path / "short.npy", np.zeros((3, 7), np.float32))
    cases = [
        ((example_path, motion, "--out", tmp_path / "o"), "no Gaussian avatar"),
        ((trained, motion, "--out", tmp_path / "o", "--camera", tmp_path / "cam.json"), "camera needs K"),
        ((trained, motion, "--out", tmp_path / "o", "--latents", tmp_path / "short.npy"), "latents must be"),
        ((trained, motion, "--out", tmp_path / "o", "--animation", tmp_path / "a.avi"), ".gif or an .mp4"),
    ]
    for args, message in cases:
        r = drape("render", *args)
        assert r.returncode == 1 and message in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    r = drape("render", trained, motion, "--out", tmp_path / "o", "--resolution", "big")
    assert r.returncode == 2


def test_training_resumes_from_its_checkpoint_and_stops_when_it_diverges(data, tmp_path):
    config = training.decoder_config("tiny", len(data.rig.joint_names), data.latents[0].shape[1])
    ckpt = str(tmp_path / "a.ckpt")
    lines = []
    training.train(data, config, training.Schedule(iterations=4, views_per_step=1), progress=lines.append,
                   checkpoint=ckpt, checkpoint_every=2)
    model, history = training.train(data, config, training.Schedule(iterations=6, views_per_step=1),
                                    progress=lines.append, checkpoint=ckpt, resume=True)
    assert any("resuming" in l and "iteration 4" in l for l in lines) and len(history) == 2
    other = training.decoder_config("small", len(data.rig.joint_names), data.latents[0].shape[1])
    with pytest.raises(_core.DrapeError, match="another decoder config"):
        training.train(data, other, training.Schedule(iterations=6), checkpoint=ckpt, resume=True)
    wild = training.Schedule(iterations=80, views_per_step=1, rates={k: v * 1e5 for k, v in training.DEFAULT_RATES.items()})
    with pytest.raises(_core.DrapeError, match="diverged"):
        training.train(data, config, wild, progress=lambda _: None)
