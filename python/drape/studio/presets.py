"""Capture settings by name. Same settings, same data: Cycles' seed and the cloth solver are
deterministic."""
from __future__ import annotations

from dataclasses import asdict, dataclass, replace

from .. import _core


@dataclass(frozen=True)
class CaptureSettings:
    cameras: int = 8            # the ring; the fixed frontal camera comes on top
    resolution: int = 256       # square images, pixels
    samples: int = 16           # Cycles samples per pixel
    seconds: float | None = None  # None: the whole motion
    ring_radius: float = 3.5    # metres from the capture volume's centre
    ring_height: float = 1.1    # camera height, metres (the frontal camera's too)
    ring_height_alt: float | None = None  # odd ring cameras sit here instead (None: all at ring_height)
    focal_mm: float | None = None  # on a 36 mm sensor; None: each camera framed to the performance
    frame_margin: float = 0.08  # automatic framing: the performance's extent plus this share fills the image
    held_out: int = 0           # ring cameras held out for novel-view evaluation (never for training)
    cloth_quality: int = 6      # cloth solver substeps per frame

    def to_dict(self) -> dict:
        return asdict(self)

    def held_out_cameras(self) -> list[int]:
        """Ring indices of the held-out cameras: spread evenly, none beside the frontal camera,
        and alternating between the two heights when the ring has two."""
        h, n = self.held_out, self.cameras
        out = [(2 * k + 1) * n // (2 * h) for k in range(h)]
        if self.ring_height_alt is not None:
            out = [i - k % 2 for k, i in enumerate(out)]  # even ring indices low, odd ones high
        return out


PRESETS = {
    # CI: five views of 2.5 s (the start of a spin) at thumbnail size; well under 3 minutes.
    "tiny": CaptureSettings(cameras=4, resolution=128, samples=4, seconds=2.5, cloth_quality=4),
    "default": CaptureSettings(),
    "full": CaptureSettings(cameras=16, resolution=512, samples=64),
    # Gaussian avatar training and novel-view evaluation: 16 views at two heights, 4 of them
    # (2 at each height) held out.
    "avatar": CaptureSettings(cameras=16, resolution=192, samples=8, ring_height_alt=1.8, held_out=4),
}


def settings(preset: str = "default", **overrides) -> CaptureSettings:
    if preset not in PRESETS:
        raise _core.DrapeError(f"unknown capture preset '{preset}'; known: {', '.join(PRESETS)}")
    chosen = {k: v for k, v in overrides.items() if v is not None}
    out = replace(PRESETS[preset], **chosen)
    if not (1 <= out.cameras <= 256 and 8 <= out.resolution <= 8192 and 1 <= out.samples <= 65536):
        raise _core.DrapeError("capture settings out of range: 1-256 cameras, 8-8192 pixels, 1-65536 samples")
    if out.seconds is not None and not out.seconds > 0:
        raise _core.DrapeError("--seconds must be positive")
    if not 0 <= out.held_out <= out.cameras // 2:
        raise _core.DrapeError(f"{out.held_out} held-out cameras: at most half of the ring's {out.cameras}")
    if out.focal_mm is not None and not 1.0 <= out.focal_mm <= 5000.0:
        raise _core.DrapeError("focal_mm must be 1-5000 mm, or None for automatic framing")
    if not 0.0 <= out.frame_margin <= 1.0:
        raise _core.DrapeError("frame_margin must be 0-1")
    return out
