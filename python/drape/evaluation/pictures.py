"""The evaluation's picture: for latents rolled out over a held-out part, the training frontal
frames whose latents are nearest, in a strip under the true frames."""
from __future__ import annotations

import numpy as np
from PIL import Image, ImageDraw

from ..dataset import load_capture


def nearest_frames_strip(methods, data, path, capture: int = 0, columns: int = 8, tile: int = 112) -> str:
    """Writes the strip for data.sequences[capture] as a PNG; rows: the truth, then each method's
    nearest training frames."""
    s = data.sequences[capture]
    shown = np.linspace(s.split, len(s.latents) - 1, columns).round().astype(int)
    bank = np.concatenate([q.latents[: q.split] for q in data.sequences])
    owners = [(k, f) for k, q in enumerate(data.sequences) for f in range(q.split)]
    captures = {}

    def frontal(k, frame):
        """The frontal frame, cropped to a square about the character (its mask's centre)."""
        if k not in captures:
            captures[k] = load_capture(data.sequences[k].name)
        c = captures[k]
        image, mask = np.asarray(c.image(c.frontal, frame)), np.asarray(c.mask(c.frontal, frame)) > 0
        ys, xs = np.nonzero(mask)
        side = max(8, int(1.4 * (np.ptp(ys) + 1))) if len(ys) else image.shape[0]
        cy, cx = (int(ys.mean()), int(xs.mean())) if len(ys) else (image.shape[0] // 2, image.shape[1] // 2)
        padded = np.pad(image, ((side, side), (side, side), (0, 0)))
        crop = padded[cy + side - side // 2: cy + side + side - side // 2, cx + side - side // 2: cx + side + side - side // 2]
        return np.asarray(Image.fromarray(crop).resize((tile, tile), Image.BILINEAR))

    z0, v0 = s.latents[s.split], s.latents[s.split] - s.latents[s.split - 1]
    rows = [("extracted (truth)", [frontal(capture, f) for f in shown])]
    for m in methods:
        r = m.rollout(s.features[s.split:], z0, v0, history=s.features[:s.split])
        if r is None:
            rows.append((m.label + ": diverged", [np.zeros_like(rows[0][1][0]) for _ in shown]))
            continue
        picks = [owners[int(np.argmin(((bank - r[0][f - s.split]) ** 2).sum(1)))] for f in shown]
        rows.append((m.label, [frontal(k, f) for k, f in picks]))
    h, w = rows[0][1][0].shape[:2]
    label_w = 260
    sheet = Image.new("RGB", (label_w + columns * w, len(rows) * h + 20), "white")
    draw = ImageDraw.Draw(sheet)
    for j, f in enumerate(shown):
        draw.text((label_w + j * w + 4, 4), f"frame {f}", fill="black")
    draw.text((6, 4), f"{data.sequences[capture].name.rstrip('/').rsplit('/', 1)[-1]}, held out", fill="black")
    for i, (label, images) in enumerate(rows):
        draw.text((6, 20 + i * h + h // 2 - 6), label, fill="black")
        for j, image in enumerate(images):
            sheet.paste(Image.fromarray(image[..., :3].astype(np.uint8)), (label_w + j * w, 20 + i * h))
    sheet.save(path)
    return str(path)
