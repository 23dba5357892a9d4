"""Drape's Python package and compiled core, as shipped inside the add-on. Everything the
add-on computes goes through here."""
from .drape import DrapeError, _core  # noqa: F401
from .drape import atomic, avatar, gains, motion, render_avatar, scene_layer  # noqa: F401
from .drape.farm import flamenco  # noqa: F401
