"""One frame of a capture fitted alone (docs/avatar-evaluation.md, "Reading"): the small decoder
config at a chosen UV map size, trained on that frame from every training camera, then scored
(PSNR over the mask) on those cameras and on the held-out ones. It bounds what the avatar's
representation reaches at a given length of training, with no motion to generalize over.

    .venv/bin/python docs/fit_one_frame.py CAPTURE UV_SIZE ITERATIONS FRAME
"""
import dataclasses
import sys

import numpy as np
import torch

from drape.training import avatar as training
from drape.training import dynamics

capture, uv, iterations, frame = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
blocks = {64: 2, 128: 3, 256: 4}
if uv not in blocks:
    sys.exit(f"UV_SIZE must be one of {sorted(blocks)}")
torch.set_num_threads(2)
data = training.prepare(dynamics.load_training_data([capture]))
config = training.decoder_config("small", len(data.rig.joint_names), data.latents[0].shape[1])
config = dataclasses.replace(config, uv_size=uv, upsample_channels=(64, 32, 32, 32)[: blocks[uv]])
model = training.init_avatar(config, data.rig)
opt = training._optimizer(model, training.DEFAULT_RATES)
cap, schedule = data.captures[0], training.Schedule()
rng, decay = np.random.default_rng(0), 0.1 ** (1 / iterations)  # the trainer's decay to a tenth
for it in range(iterations):
    for group in opt.param_groups:
        group["lr"] = training.DEFAULT_RATES[group["name"]] * decay ** it
    opt.zero_grad()
    for k in rng.choice(len(cap.training_cameras), 2):
        loss, _, _ = training.view_loss(model, data, 0, frame, cap.training_cameras[k], schedule)
        (loss / 2).backward()
    opt.step()


def score(cameras):
    scores = []
    with torch.no_grad():
        for camera in cameras:
            _, rgb, target = training.view_loss(model, data, 0, frame, camera, schedule)
            scores.append(training.psnr(rgb, target, data.target(0, frame, camera)[1]))
    return np.mean(scores)


print(f"{len(model.texels)} Gaussians on a {uv}x{uv} map, {iterations} steps: "
      f"{score(cap.training_cameras):.2f} dB on the {len(cap.training_cameras)} training cameras, "
      f"{score(cap.held_out_cameras):.2f} dB on the {len(cap.held_out_cameras)} held-out ones")
