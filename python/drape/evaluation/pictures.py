"""The evaluation's pictures: for latents rolled out over a held-out part or a mocap capture,
the training frontal frames whose latents are nearest, in a strip under the true frames."""
from __future__ import annotations

import numpy as np
from PIL import Image, ImageDraw

from ..dataset import load_capture


def nearest_frames_strip(methods, data, path, sequence=None, columns: int = 8, tile: int = 112) -> str:
    """Writes the strip as a PNG; rows: the truth, then each method's nearest training frames.
    By default over the held-out part of data.sequences[0], rolled out from the true state
    there; given a `sequence` that trained nothing (a mocap capture), over the whole of it from
    its first frame at rest."""
    held_out = sequence is None
    s = data.sequences[0] if held_out else sequence
    start = s.split if held_out else 0
    shown = np.linspace(start, len(s.latents) - 1, columns).round().astype(int)
    bank = np.concatenate([q.latents[: q.split] for q in data.sequences])
    owners = [(q.name, f) for q in data.sequences for f in range(q.split)]
    captures = {}

    def frontal(name, frame):
        """The frontal frame, cropped to a square about the character (its mask's centre)."""
        if name not in captures:
            captures[name] = load_capture(name)
        c = captures[name]
        image, mask = np.asarray(c.image(c.frontal, frame)), np.asarray(c.mask(c.frontal, frame)) > 0
        ys, xs = np.nonzero(mask)
        side = max(8, int(1.4 * (np.ptp(ys) + 1))) if len(ys) else image.shape[0]
        cy, cx = (int(ys.mean()), int(xs.mean())) if len(ys) else (image.shape[0] // 2, image.shape[1] // 2)
        padded = np.pad(image, ((side, side), (side, side), (0, 0)))
        crop = padded[cy + side - side // 2: cy + side + side - side // 2, cx + side - side // 2: cx + side + side - side // 2]
        return np.asarray(Image.fromarray(crop).resize((tile, tile), Image.BILINEAR))

    if held_out:
        z0, v0, history = s.latents[start], s.latents[start] - s.latents[start - 1], s.features[:start]
    else:
        z0, v0, history = s.latents[0], np.zeros_like(s.latents[0]), None
    rows = [("extracted (truth)", [frontal(s.name, f) for f in shown])]
    for m in methods:
        r = m.rollout(s.features[start:], z0, v0, history=history)
        if r is None:
            rows.append((m.label + ": diverged", [np.zeros_like(rows[0][1][0]) for _ in shown]))
            continue
        picks = [owners[int(np.argmin(((bank - r[0][f - start]) ** 2).sum(1)))] for f in shown]
        rows.append((m.label, [frontal(k, f) for k, f in picks]))
    h, w = rows[0][1][0].shape[:2]
    label_w = 260
    sheet = Image.new("RGB", (label_w + columns * w, len(rows) * h + 20), "white")
    draw = ImageDraw.Draw(sheet)
    for j, f in enumerate(shown):
        draw.text((label_w + j * w + 4, 4), f"frame {f}", fill="black")
    draw.text((6, 4), f"{s.name.rstrip('/').rsplit('/', 1)[-1]}, " + ("held out" if held_out else "never trained on"),
              fill="black")
    for i, (label, images) in enumerate(rows):
        draw.text((6, 20 + i * h + h // 2 - 6), label, fill="black")
        for j, image in enumerate(images):
            sheet.paste(Image.fromarray(image[..., :3].astype(np.uint8)), (label_w + j * w, 20 + i * h))
    sheet.save(path)
    return str(path)
