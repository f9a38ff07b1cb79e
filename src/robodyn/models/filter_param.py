"""The ``filter`` hyperparameter of a model kind: checked, kept in model files, read back.

Units: cut-offs in Hz, windows in samples (:mod:`robodyn.signals.filtering`).

A kind that filters its signals (:class:`~robodyn.models.rigid_body.RigidBody`, the
physically structured kinds of :mod:`.physical_networks`) takes ``filter=FilterSettings(...)``
(default ``FilterSettings()``: no filter, the signals of :mod:`robodyn.signals.discretisation`
exactly). A model file stores it as ``{"FilterSettings": {...}}`` (the settings as given,
cut-off ``None`` where defaulted: the default depends only on Tp, which the file keeps),
beside the other hyperparameters, and :meth:`FilterParam.params_from_json` turns that back
into the settings before the kind checks them.
"""

from __future__ import annotations

from typing import Any

from ..errors import ModelFileError, SettingsError
from ..signals.filtering import FilterSettings, check_filter

__all__ = ["FilterParam", "TAG"]

#: The key that marks a filter in a model file's settings.
TAG = "FilterSettings"


class FilterParam:
    """Mixin for an :class:`~robodyn.models.base.IdentifiedModel` kind with a ``filter``
    hyperparameter (listed first in the bases: it wraps the base class's file handling)."""

    def _check_filter(self) -> FilterSettings:
        """The settings, or a SettingsError naming the fix."""
        return check_filter(self.filter)  # type: ignore[attr-defined]

    def stored_params(self) -> dict[str, Any]:
        stored = super().stored_params()  # type: ignore[misc]
        if isinstance(stored.get("filter"), FilterSettings):
            stored["filter"] = {TAG: stored["filter"].describe()}
        return stored

    @staticmethod
    def decode_filter(params: dict[str, Any], source: str) -> dict[str, Any]:
        """``params`` with a stored ``{"FilterSettings": {...}}`` made settings again (a
        FilterSettings, or no filter, is left as it is); ModelFileError if it is neither."""
        value = params.get("filter")
        if "filter" not in params or isinstance(value, FilterSettings):
            return params
        if not (isinstance(value, dict) and set(value) == {TAG} and isinstance(value[TAG], dict)):
            raise ModelFileError(f"{source}: setting 'filter' is {str(value)[:60]}, not filter settings; "
                                 "fix: retrain the model")
        try:
            return {**params, "filter": FilterSettings.from_dict(value[TAG], source=source)}
        except (SettingsError, TypeError, ValueError) as exc:
            raise ModelFileError(f"{source}: setting 'filter' is not valid filter settings "
                                 f"({' '.join(str(exc).split())[:200]}); fix: retrain the model") from None

    @classmethod
    def params_from_json(cls, stored: dict[str, Any], source: str) -> dict[str, Any]:
        return super().params_from_json(cls.decode_filter(stored, source), source)  # type: ignore[misc]
