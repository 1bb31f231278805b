"""Choosing a force model by name (``wbmpc run --force-model NAME``).

The names are :data:`FORCE_MODELS`; :func:`make_force_model` builds one, from
identified parameters or a saved model file (:mod:`wbmpc.force.files`).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from wbmpc.core.errors import InvalidProblemError
from wbmpc.force.files import load_force_model
from wbmpc.force.model import (
    ForceModel,
    FrictionForceModel,
    FrictionParams,
    ReactiveForceModel,
)
from wbmpc.force.online import OnlineForceModel, OnlineSettings

FORCE_MODELS = ("reactive", "friction", "online")


def make_force_model(
    name: str,
    *,
    params: FrictionParams | None = None,
    path: str | Path | None = None,
    **online_settings: object,
) -> ForceModel:
    """The model ``wbmpc run --force-model NAME`` selects.

    ``reactive``: no parameters. ``friction``: identified ``params`` or a model
    file ``path`` (:func:`wbmpc.force.files.load_force_model`) is required.
    ``online``: starts from ``path`` (a saved online model continues learning;
    a friction file seeds it) or ``params``, or learns from nothing;
    ``online_settings`` are :class:`wbmpc.force.online.OnlineSettings` fields.
    """
    if name not in FORCE_MODELS:
        raise InvalidProblemError(
            "force_model",
            f"unknown force model {name!r}; expected one of {', '.join(FORCE_MODELS)}",
        )
    if online_settings and name != "online":
        raise InvalidProblemError(
            "online_settings", f"only the online model takes them, not {name!r}"
        )
    loaded = load_force_model(path) if path is not None else None
    if name == "reactive":
        return ReactiveForceModel()
    if name == "friction":
        if isinstance(loaded, FrictionForceModel | OnlineForceModel):
            params = loaded.params
        if params is None:
            raise InvalidProblemError(
                "force_model",
                "'friction' needs identified parameters: a model file (fit_friction on samples "
                "of a reactive run, then save_force_model) or FrictionParams",
            )
        return FrictionForceModel(params)
    try:
        settings = OnlineSettings(**online_settings)  # type: ignore[arg-type]
    except TypeError as exc:
        raise InvalidProblemError("online_settings", str(exc)) from exc
    if isinstance(loaded, OnlineForceModel):
        return replace(loaded.new_run(), settings=settings) if online_settings else loaded.new_run()
    if isinstance(loaded, FrictionForceModel):
        params = loaded.params
    return OnlineForceModel.start(settings, params)
