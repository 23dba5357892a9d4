"""The core's encoder and decoder against the PyTorch reference on the same weights, stage by
stage (docs/avatar-model.md)."""
import json

import numpy as np
import pytest
import torch

from drape import _core
from drape.models.decoder import AvatarDecoder, DecoderConfig, PoseEncoder, folded_state, preset


def _randomize(module, seed):
    """Weights well away from an initialization's symmetries: the zero head, unit norms."""
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in module.parameters():
            p.copy_(torch.randn(p.shape, generator=g) * (0.5 / max(1, p.shape[-1]) ** 0.5) + 0.05 * torch.randn(p.shape, generator=g))


class _Both(torch.nn.Module):
    """Encoder and decoder under the names the avatar file uses."""

    def __init__(self, config):
        super().__init__()
        self.encoder, self.decoder = PoseEncoder(config), AvatarDecoder(config)


def _pair(config, seed=0):
    torch.manual_seed(seed)
    model = _Both(config)
    _randomize(model, seed)
    n = config.uv_size ** 2 // 3
    state = folded_state(model)
    state.update(offsets=np.zeros((n, 3), np.float32), rotations=np.tile(np.float32([1, 0, 0, 0]), (n, 1)),
                 log_scales=np.zeros((n, 3), np.float32), opacity_logits=np.zeros(n, np.float32),
                 colours=np.zeros((n, 3), np.float32))
    core = _core.GaussianAvatarModel(json.dumps(config.to_dict()), np.arange(n, dtype=np.int32) * 3, state)
    return model, _core.AvatarDecoder(core)


def _reference_stages(model, pose, z):
    with torch.no_grad():
        p = model.encoder(pose[None])
        dec = model.decoder
        x = dec.tokens(p, z[None])
        h = dec.latent(x)
        f = dec.feature_map(h)
        feature = f[0].permute(1, 2, 0).reshape(-1, dec.config.width)
        ups = []
        for block in dec.upsample:
            f = block(f)
            ups.append(f[0].permute(1, 2, 0).reshape(-1, f.shape[1]))
        maps = dec.head(f)[0].permute(1, 2, 0)
        full = dec(p, z[None])[0].permute(1, 2, 0)
    return {"driving": p, "tokens": x[0], "latent": h[0], "features": feature, "upsampled": ups,
            "maps": maps, "full": full}


def _close(core, ref, name, tol=1e-4):
    ref = np.asarray(ref, np.float64)
    err = np.abs(np.asarray(core, np.float64) - ref).max() / max(1e-6, np.abs(ref).max())
    assert err < tol, f"{name}: relative error {err:.2e}"


@pytest.mark.parametrize("name", ["tiny", "small"])
def test_every_stage_matches_pytorch(name, isa):
    assert _core.system()["kernels"]["decoder loops"] == ("avx512" if isa == "amx" else isa)
    config = preset(name, joints=5)
    model, core = _pair(config, seed=1)
    g = torch.Generator().manual_seed(2)
    pose, z = torch.randn(6 * 5, generator=g), torch.randn(128, generator=g)
    ref = _reference_stages(model, pose, z)
    out = core.run(pose.numpy(), z.numpy(), threads=2, stages=True)
    for key in ("driving", "tokens", "latent", "features"):
        _close(out[key], ref[key], key)
    assert len(out["upsampled"]) == len(config.upsample_channels)
    for b, (c, r) in enumerate(zip(out["upsampled"], ref["upsampled"])):
        _close(c, r, f"upsampling block {b}")
    _close(out["maps"], ref["maps"], "maps")
    _close(out["maps"], ref["full"], "maps against the whole forward")
    assert out["maps"].shape == (config.uv_size, config.uv_size, config.head_channels)
    assert np.abs(out["maps"]).max() > 1e-3  # the test compares numbers, not zeros


@pytest.mark.parametrize("name", ["tiny", "small"])
def test_thread_count_does_not_change_results(name):
    config = preset(name, joints=3)
    _, core = _pair(config, seed=3)
    pose, z = np.random.default_rng(0).normal(size=(2, 18)).astype(np.float32), np.ones(128, np.float32)
    one = core.run(pose[0], z, threads=1)["maps"]
    for threads in (2, 3):
        np.testing.assert_array_equal(one, core.run(pose[0], z, threads=threads)["maps"])
    assert not np.array_equal(one, core.run(pose[1], z, threads=1)["maps"])


def test_config_round_trips_and_rejects_bad_sizes():
    config = preset("small", joints=22)
    assert DecoderConfig.from_dict(json.loads(json.dumps(config.to_dict()))) == config
    good = config.to_dict()
    for change, message in ((dict(width=130), "multiple of heads"), (dict(uv_size=64), "uv_size"),
                            (dict(blocks=0), "blocks"), (dict(sh_degree=7), "sh_degree"), (dict(bogus=1), "unknown")):
        with pytest.raises(_core.DrapeError, match=message):
            _core.GaussianAvatarModel(json.dumps({**good, **change}), np.zeros(1, np.int32), {})
    bad = dict(good)
    del bad["tokens"]
    with pytest.raises(_core.DrapeError, match="'tokens' is missing"):
        _core.GaussianAvatarModel(json.dumps(bad), np.zeros(1, np.int32), {})


def test_mismatched_tensors_are_refused():
    config = preset("tiny", joints=2)
    model, _ = _pair(config)
    n = 4
    state = folded_state(model)
    state.update(offsets=np.zeros((n, 3), np.float32), rotations=np.zeros((n, 4), np.float32),
                 log_scales=np.zeros((n, 3), np.float32), opacity_logits=np.zeros(n, np.float32),
                 colours=np.zeros((n, 3), np.float32))
    texels = np.arange(n, dtype=np.int32)
    cfg = json.dumps(config.to_dict())
    _core.GaussianAvatarModel(cfg, texels, state)
    cases = {
        "missing": ({k: v for k, v in state.items() if k != "decoder.head.bias"}, "'decoder.head.bias' is missing"),
        "shape": ({**state, "decoder.z_tokens.weight": np.zeros((3, 3), np.float32)}, "z_tokens.weight' has shape"),
        "nan": ({**state, "colours": np.full((n, 3), np.nan, np.float32)}, "NaN"),
        "extra": ({**state, "decoder.extra": np.zeros(2, np.float32)}, "not part of this decoder config"),
    }
    for what, (tensors, message) in cases.items():
        with pytest.raises(_core.DrapeError, match=message):
            _core.GaussianAvatarModel(cfg, texels, tensors)
    with pytest.raises(_core.DrapeError, match="out of order"):
        _core.GaussianAvatarModel(cfg, texels[::-1].copy(), state)
    decoder = _core.AvatarDecoder(_core.GaussianAvatarModel(cfg, texels, state))
    with pytest.raises(_core.DrapeError, match="z holds NaN"):
        decoder.run(np.zeros(12, np.float32), np.full(128, np.nan, np.float32))
    with pytest.raises(_core.DrapeError, match="pose_input must have shape"):
        decoder.run(np.zeros(11, np.float32), np.zeros(128, np.float32))


def test_the_papers_config_runs_and_matches_pytorch():
    """Table S1's sizes (360 M parameters, about 680 GFLOP a frame): loads, runs, agrees."""
    torch.set_num_threads(2)
    config = preset("paper", joints=21)
    model, core = _pair(config, seed=1)
    g = torch.Generator().manual_seed(2)
    pose, z = torch.randn(6 * 21, generator=g), torch.randn(128, generator=g)
    with torch.no_grad():
        ref = model.decoder(model.encoder(pose[None]), z[None])[0].permute(1, 2, 0)
    maps = core.run(pose.numpy(), z.numpy(), threads=2)["maps"]
    assert maps.shape == (512, 512, config.head_channels)
    _close(maps, ref, "maps")
