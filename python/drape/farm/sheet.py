"""A contact sheet of a batch's renders, for review: a row per rendered shot variant, frames
evenly spread along it, each labelled; frames not rendered yet are left blank."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import _core
from ..atomic import replacing
from .plan import Plan
from .tasks import outputs


def contact_sheet(plan: Plan, path, columns: int = 6, cell: int = 160) -> Path:
    from PIL import Image, ImageDraw

    rows = {}
    for task in plan.tasks:
        if task.kind == "render" and task.shot.format == "png":
            rows.setdefault((task.shot.name, task.variant.name), []).extend(outputs(plan, task)[:-1])
    if not rows:
        raise _core.DrapeError(f"{plan.listing.path}: no shot renders PNG frames, so there is no sheet to draw")
    label = 18
    sheet = Image.new("RGB", (columns * cell, len(rows) * (cell + label)), (38, 38, 44))
    draw = ImageDraw.Draw(sheet)
    found = 0
    for r, ((shot, variant), frames) in enumerate(rows.items()):
        y = r * (cell + label)
        draw.text((4, y + 3), f"{shot} / {variant}", fill=(230, 230, 230))
        for c, k in enumerate(np.linspace(0, len(frames) - 1, min(columns, len(frames))).round().astype(int)):
            if not frames[k].is_file():
                continue
            with Image.open(frames[k]) as im:
                frame = im.convert("RGBA")
            frame.thumbnail((cell, cell))
            tile = Image.new("RGBA", frame.size, (38, 38, 44, 255))
            tile.alpha_composite(frame)
            sheet.paste(tile.convert("RGB"), (c * cell + (cell - frame.width) // 2, y + label))
            draw.text((c * cell + 4, y + label + cell - 14), frames[k].stem.split("_")[-1], fill=(200, 200, 120))
            found += 1
    if not found:
        raise _core.DrapeError(f"{plan.listing.path}: no frames rendered yet in {plan.listing.out}")
    path = Path(path)
    with replacing(path) as partial:
        sheet.save(partial)
    return path
