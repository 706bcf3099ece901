"""The on-disk cache of FMUs built from this source tree and of unpacked FMUs
(``$TOPFUEL_CACHE`` or ~/.cache/topfuel).  No physics, no stepping."""
from __future__ import annotations

import os
import shutil
import tempfile
import time
from pathlib import Path

COMPLETE = ".complete"


def cache_base() -> Path:
    return Path(os.environ.get("TOPFUEL_CACHE", Path.home() / ".cache" / "topfuel"))


def publish(d: Path, fill) -> Path:
    """The folder ``d``, filled once by ``fill(folder)``: built in a sibling
    temporary folder, marked complete and renamed into place, so concurrent
    runs never see a half-built folder (a stale incomplete ``d`` from a
    killed run is replaced).  Returns ``d``."""
    d = Path(d)
    if (d / COMPLETE).exists():
        return d
    d.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{d.name}-", dir=d.parent))
    try:
        fill(tmp)
        (tmp / COMPLETE).write_text("ok\n")
        try:
            os.rename(tmp, d)
        except OSError:                        # another run got there first, or a stale folder
            if not (d / COMPLETE).exists():
                shutil.rmtree(d, ignore_errors=True)
                os.rename(tmp, d)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return d


def prune_cache(base: Path, keep: int = 4, min_age_s: float = 3600.0) -> None:
    """Delete cached FMU builds (``fmus*-<hash>``) and unpacked FMUs of older
    source trees: per kind, all but the ``keep`` newest, and only those not
    touched for ``min_age_s`` (a concurrent run may still be loading one)."""
    now = time.time()
    groups: dict[str, list[Path]] = {}
    for d in base.glob("fmus*-*"):
        if d.is_dir() and not d.name.startswith("."):
            groups.setdefault(d.name.split("-")[0], []).append(d)
    unpacked = base / "unpacked"
    if unpacked.is_dir():
        for d in unpacked.iterdir():
            if d.is_dir() and not d.name.startswith("."):
                groups.setdefault("unpacked/" + d.name.rsplit("-", 1)[0], []).append(d)
    for dirs in groups.values():
        dirs.sort(key=lambda d: d.stat().st_mtime, reverse=True)
        for d in dirs[keep:]:
            if now - d.stat().st_mtime > min_age_s:
                shutil.rmtree(d, ignore_errors=True)
