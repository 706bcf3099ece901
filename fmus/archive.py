"""Safe extraction of .fmu and .ssp (zip) archives."""
from __future__ import annotations

import zipfile
from pathlib import Path, PurePosixPath, PureWindowsPath

from ..errors import InputError


def check_member(archive, name: str) -> None:
    """Raise InputError if zip member ``name`` would land outside the target folder."""
    posix = PurePosixPath(name.replace("\\", "/"))
    win = PureWindowsPath(name)
    if (not name or posix.is_absolute() or win.is_absolute() or win.drive or ".." in posix.parts
            or "\x00" in name):
        raise InputError(f"{archive}: unsafe member path {name!r} (absolute or '..'): refusing to extract")


def safe_extract(zip_path, dest) -> Path:
    """Extract ``zip_path`` into ``dest`` (created); every member is checked
    first, so nothing is written from an archive with an absolute or ``..``
    member path.  Returns ``dest``."""
    zip_path, dest = Path(zip_path), Path(dest)
    try:
        zf = zipfile.ZipFile(zip_path)
    except FileNotFoundError:
        raise InputError(f"{zip_path}: no such file") from None
    except zipfile.BadZipFile:
        raise InputError(f"{zip_path}: not a zip archive") from None
    with zf:
        infos = zf.infolist()
        for info in infos:
            check_member(zip_path, info.filename)
            if (info.external_attr >> 16) & 0o170000 == 0o120000:
                raise InputError(f"{zip_path}: member {info.filename!r} is a symbolic link: refusing to extract")
        dest.mkdir(parents=True, exist_ok=True)
        root = dest.resolve()
        for info in infos:
            target = (root / info.filename).resolve()
            if target != root and root not in target.parents:
                raise InputError(f"{zip_path}: member {info.filename!r} leaves {dest}: refusing to extract")
        zf.extractall(root)
    return dest
