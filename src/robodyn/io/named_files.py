"""The one trust policy for a file that names another file: a data or model file naming its URDF.

A file robodyn reads on a user's word (a dataset, a model file) may name a URDF in its
metadata. That file comes from someone else, so the name is not followed as given: the URDF
is opened only

- inside a folder the caller allows (the naming file's own folder, from the command line),
  by a name relative to it, or, for files written when names were absolute, by the name of
  the file alone beside the naming file;
- as a regular file of at most :data:`MAX_URDF_BYTES`;
- with the SHA-256 the naming file records (an edited URDF is another robot).

:func:`urdf_named_inside` applies it for the oracle floor of :mod:`robodyn.evaluation` and
for a rigid-body model file (:mod:`robodyn.models.rigid_body`); each gives the reason in its
own words (``named_by``, ``owner``).
"""

from __future__ import annotations

import hashlib
import os
import stat
from pathlib import Path

__all__ = ["MAX_URDF_BYTES", "urdf_named_inside"]

#: The largest URDF file robodyn opens on another file's word, bytes.
MAX_URDF_BYTES = 4 * 2**20


def urdf_named_inside(description: dict, base_dir: Path, *, named_by: str = "the data name",
                      owner: str = "data file") -> tuple[dict | None, str]:
    """The URDF robot description of ``description`` with its resolved path, if the policy
    (module docstring) lets it be opened from ``base_dir``; else None and the reason.

    Parameters
    ----------
    description : dict
        A robot description from a file's metadata: ``{"name": "urdf", "path": str,
        "sha256": str, ...}``.
    base_dir : Path
        The folder the URDF must lie in (the naming file's own).
    named_by, owner : str
        Words for the reason: who names the URDF ("the data name", "the model file names")
        and whose folder it must lie in ("data file", "model file").

    Returns
    -------
    description : dict or None
        ``description`` with ``"path"`` the absolute path of the file found.
    reason : str
        Empty when found; else one phrase naming the file (by its name only) and what is wrong.
    """
    path, digest = description.get("path"), description.get("sha256")
    if not isinstance(path, str) or not isinstance(digest, str) or len(path) > 4096:
        return None, f"{named_by} a URDF without a path and SHA-256"
    label = repr(Path(path).name[:80])  # which file, for the message (the name only)
    folder = base_dir.resolve()
    candidate = Path(path) if os.path.isabs(path) else folder / path
    try:
        resolved = candidate.resolve(strict=True)
    except (OSError, RuntimeError):
        resolved = None
    if os.path.isabs(path) and (resolved is None or folder not in resolved.parents):
        # an absolute path (files written before names were relative): the file of that
        # name beside this one, which the hash below must still match
        try:
            resolved = (folder / Path(path).name).resolve(strict=True)
        except (OSError, RuntimeError, ValueError):
            resolved = None
    if resolved is None:
        return None, f"the URDF {label} {named_by} does not exist"
    if folder not in resolved.parents:
        return None, f"the URDF {label} {named_by} lies outside the {owner}'s folder"
    try:
        info = resolved.stat()
    except OSError:
        return None, f"the URDF {label} {named_by} cannot be read"
    if not stat.S_ISREG(info.st_mode) or info.st_size > MAX_URDF_BYTES:
        return None, f"the URDF {label} {named_by} is not a regular file under {MAX_URDF_BYTES // 2**20} MiB"
    with open(resolved, "rb") as f:
        raw = f.read(MAX_URDF_BYTES + 1)
    if hashlib.sha256(raw).hexdigest() != digest:
        return None, f"the URDF {label} {named_by} has changed (its SHA-256 differs from the one in meta)"
    return {**description, "path": str(resolved)}, ""
