"""What a complete stage holds, as its completion record lists it: every artifact's size and
sha256, so that a run directory proves its own integrity when it is resumed, copied or read
months later (``devjax check``).

``manifest(folder)`` lists a stage folder's files (all but done.json, which holds the list);
``damage(folder, listed)`` says, file by file, how the folder differs from the list: a file
missing, of another size, or of other content. Files added after the stage (none are, by
devjax) are not damage.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

DONE = "done.json"
_CHUNK = 1 << 20


def sha256(path: Path) -> str:
    """The file's sha256, read a megabyte at a time."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while chunk := f.read(_CHUNK):
            h.update(chunk)
    return h.hexdigest()


def manifest(folder: Path) -> dict[str, dict]:
    """{path relative to ``folder``: {"bytes": size, "sha256": digest}} of every file under
    it but its done.json, in sorted order."""
    out = {}
    for p in sorted(folder.rglob("*")):
        if p.is_file() and p.relative_to(folder).as_posix() != DONE:
            out[p.relative_to(folder).as_posix()] = {"bytes": p.stat().st_size,
                                                     "sha256": sha256(p)}  # fmt: skip
    return out


def damage(folder: Path, listed: dict[str, dict]) -> list[str]:
    """How ``folder`` differs from its listed artifacts, one sentence a damaged file (empty:
    intact). Sizes are compared first, so a truncated file costs no hashing."""
    out = []
    for name, want in listed.items():
        p = folder / name
        if not p.is_file():
            out.append(f"{name} is missing")
            continue
        size = p.stat().st_size
        if size != want["bytes"]:
            out.append(f"{name} is {size:,} bytes, its stage wrote {want['bytes']:,}")
        elif sha256(p) != want["sha256"]:
            out.append(f"{name} has changed since its stage wrote it (sha256 differs)")
    return out
