"""Files that appear whole or not at all: written under a temporary name in the same folder,
then renamed over the final name (a rename within one file system is atomic)."""
from __future__ import annotations

import contextlib
import os
import uuid
from pathlib import Path

PARTIAL = ".partial-"  # in every temporary name, so that a reader can tell one from an output


@contextlib.contextmanager
def replacing(path: os.PathLike | str):
    """Yields a temporary path beside `path`, with the same suffix (writers pick their format by
    it) and a name no other writer uses (machines sharing storage can share process ids); renames
    it to `path` when the block ends without an error and removes it otherwise."""
    path = Path(path)
    tmp = path.with_name(f"{path.stem}{PARTIAL}{os.getpid()}-{uuid.uuid4().hex[:12]}{path.suffix}")
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)

