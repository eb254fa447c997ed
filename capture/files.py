"""Files written whole or not at all, by any number of writers at once."""

import os
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


@contextmanager
def replacing(path: str | Path) -> Iterator[Path]:
    """A temporary path beside `path` to write to; when the block ends, it replaces `path` in
    one step (a reader sees the old file or the new one, never half of one), or, if the block
    raised, it is removed. The name is hidden and this call's own, so that writers of the same
    file at once (two trainings building one dataset's windows cache) never share or delete
    each other's, and keeps `path`'s suffix (numpy's savez appends ".npz" to any other)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}-{uuid.uuid4().hex[:8]}.tmp{path.suffix}")
    try:
        yield tmp
        tmp.replace(path)
    finally:
        tmp.unlink(missing_ok=True)
