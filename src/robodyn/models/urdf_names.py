"""The URDF a model file names: by its name relative to the model file, with its SHA-256.

A model file that needs a URDF (a rigid-body model of a URDF robot) stores the robot's
description with ``"path"`` relative to the model file's folder and the file's hash, so a
folder holding ``rb.npz`` and ``arm.urdf`` can be moved or copied as a whole. Loading
opens the URDF only inside the model file's folder and only with that hash
(:func:`robodyn.io.named_files.urdf_named_inside`); a file written before this (an absolute path)
still loads where the URDF, unchanged, lies beside it.

Saving refuses a model whose URDF lies outside the folder it is saved to (the file could
never be loaded); ``robodyn train`` copies the URDF beside the model instead
(:func:`copy_urdf_beside`), never over a different file of the same name.
"""

from __future__ import annotations

import hashlib
import os
import shutil
from pathlib import Path
from typing import Any

from ..errors import ModelFileError, SettingsError
from ..io.atomic import atomic_write, check_writable

__all__ = ["copy_urdf_beside", "relative_urdf_names", "save_with_urdf", "urdf_outside"]


def _is_urdf(value: Any) -> bool:
    return isinstance(value, dict) and value.get("name") == "urdf" and isinstance(value.get("path"), str)


#: the key under which a kind holds another kind's settings or state (the hybrid's
#: rigid-body part: settings tagged ``{"RigidBody": {...}}``, state a dict): searched too
NESTED = "rigid_body"


def _nested(section: dict[str, Any]) -> tuple[dict[str, Any] | None, str | None]:
    """The nested part's settings or state, and its tag (None for a state)."""
    value = section.get(NESTED)
    if isinstance(value, dict) and set(value) == {"RigidBody"} and isinstance(value["RigidBody"], dict):
        return value["RigidBody"], "RigidBody"
    return (value, None) if isinstance(value, dict) else (None, None)


def _urdfs(section: dict[str, Any]):
    """The URDF robot descriptions among the top-level values of a model file's params or
    state (the model's own robot; a training data's meta further down only records one),
    and those of a nested part's (:data:`NESTED`)."""
    inner, _ = _nested(section)
    return [value for value in section.values() if _is_urdf(value)] + ([] if inner is None else _urdfs(inner))


def _inside(path: Path, folder: Path) -> bool:
    return folder in path.parents


def relative_urdf_names(section: dict[str, Any], model_path: str | os.PathLike) -> dict[str, Any]:
    """A model file's params or state with its URDF's path relative to the folder of
    ``model_path``, as a POSIX name (``"arm.urdf"``, ``"urdf/arm.urdf"``). A URDF outside
    that folder is named by the file of its name and hash beside the model (its copy).

    Raises
    ------
    ModelFileError
        A URDF lies outside that folder and no copy lies beside the model: the file could
        not be loaded (the message names the URDF, the folder and the fix).
    """
    folder = Path(model_path).resolve().parent
    out = dict(section)
    inner, tag = _nested(section)
    if inner is not None:
        named = relative_urdf_names(inner, model_path)
        out[NESTED] = named if tag is None else {tag: named}
    for key, value in section.items():
        if not _is_urdf(value):
            continue
        resolved = Path(value["path"]).resolve()  # as robots.get opens it
        if _inside(resolved, folder):
            out[key] = {**value, "path": resolved.relative_to(folder).as_posix()}
        elif (folder / resolved.name).is_file() and _sha256(folder / resolved.name) == value.get("sha256"):
            out[key] = {**value, "path": resolved.name}
        else:
            raise ModelFileError(
                f"{model_path}: the model's URDF {resolved} is not in the model file's folder {folder}, "
                f"and robodyn opens a URDF only beside its model file; fix: save the model in {resolved.parent}, "
                f"or copy {resolved.name} into {folder} first (robodyn train does that)")
    return out


def urdf_outside(params: dict[str, Any], model_path: str | os.PathLike) -> list[tuple[Path, Path, str]]:
    """The URDFs the settings name that lie outside the folder of ``model_path``: (the
    file, where its copy goes beside the model, its SHA-256), checked before any work.

    Raises
    ------
    SettingsError
        Where the copy would go lies a different file of the same name (it is never
        overwritten): the message names both and the fix.
    """
    folder = Path(model_path).resolve().parent
    out = []
    for description in _urdfs(params):
        source = Path(description["path"]).resolve()
        if _inside(source, folder) or not source.is_file():
            continue  # beside the model already; or no file, which fit reports
        target = folder / source.name
        digest = str(description.get("sha256", ""))
        if target.exists() and _sha256(target) != digest:
            raise SettingsError(
                f"{target} exists and differs from the URDF {source} the model needs beside it; fix: "
                f"choose another --out folder, or move {target.name} out of {folder} (robodyn never overwrites it)")
        out.append((source, target, digest))
    return out


def copy_urdf_beside(copies: list[tuple[Path, Path, str]]) -> list[Path]:
    """Copy each URDF of :func:`urdf_outside` beside the model, atomically; skip a copy that
    is already there (same bytes). Returns the files created (for clean-up on failure)."""
    created = []
    for source, target, digest in copies:
        if target.exists() and _sha256(target) == digest:
            continue
        check_writable(target)
        if _sha256(source) != digest:
            raise SettingsError(f"{source} changed since training started (its SHA-256 differs); fix: rerun train")
        with open(source, "rb") as f:
            atomic_write(target, lambda out: shutil.copyfileobj(f, out))
        created.append(target)
    return created


def save_with_urdf(model: Any, path: str | os.PathLike, copies: list[tuple[Path, Path, str]]) -> None:
    """Copy the URDFs of :func:`urdf_outside` beside ``path``, then ``model.save(path)``; a
    copy made here is removed again if the save fails."""
    created = copy_urdf_beside(copies)
    try:
        model.save(path)
    except BaseException:
        for target in created:
            target.unlink(missing_ok=True)
        raise


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()
