"""The options several commands share: ``--set``, and the hover-detection thresholds.

:func:`hover_options` gives a command the six ``--max-speed`` ... ``--max-spike`` options in
place of its ``hover`` parameter, with :class:`~quadtune.ulog.segments.HoverThresholds`'s own
defaults, and calls it with one ``HoverThresholds``.
"""

from __future__ import annotations

import functools
import inspect
from collections.abc import Callable
from typing import Annotated, Any

import typer

__all__ = ["SetOpt", "hover_options", "HOVER_OPTIONS"]

SetOpt = Annotated[
    list[str] | None,
    typer.Option("--set", help="Override a config value: key.path=value (repeatable)."),
]

#: The hover options: HoverThresholds field -> option and its help.
HOVER_OPTIONS = {
    "max_speed_m_s": ("--max-speed", "Hover: max speed |v|, m/s."),
    "max_rate_deg_s": ("--max-rate", "Hover: max body rate |omega|, deg/s."),
    "max_thrust_std": ("--max-thrust-std", "Hover: max rolling std of the thrust."),
    "min_duration_s": ("--min-duration", "Hover: min duration after trimming, s."),
    "trim_s": ("--trim-ends", "Hover: seconds cut at each end (transients)."),
    "max_spike_s": ("--max-spike", "Hover: a criterion failing for less than this (s) is a spike."),
}


def _param_name(option: str) -> str:
    """``--max-speed`` -> ``max_speed``, the parameter typer makes of it."""
    return option.removeprefix("--").replace("-", "_")


def hover_options(command: Callable[..., None]) -> Callable[..., None]:
    """``command`` with its parameter ``hover`` (a HoverThresholds) shown as the hover options.

    The options take ``hover``'s place in the help; their defaults are HoverThresholds' own,
    and an invalid value is HoverThresholds' ConfigError (one error line, exit 2).
    """
    from quadtune.ulog.segments import HoverThresholds

    defaults = HoverThresholds()
    signature = inspect.signature(command)
    params = list(signature.parameters.values())
    at = [p.name for p in params].index("hover")
    options = [
        inspect.Parameter(
            _param_name(option),
            params[at].kind,
            default=getattr(defaults, field),
            annotation=Annotated[float, typer.Option(option, help=help_)],
        )
        for field, (option, help_) in HOVER_OPTIONS.items()
    ]

    @functools.wraps(command)
    def with_hover(**kwargs: Any) -> None:
        fields = {f: kwargs.pop(_param_name(option)) for f, (option, _) in HOVER_OPTIONS.items()}
        command(**kwargs, hover=HoverThresholds(**fields))

    shown = [*params[:at], *options, *params[at + 1 :]]
    with_hover.__signature__ = signature.replace(parameters=shown)  # type: ignore[attr-defined]
    annotations = dict(command.__annotations__)
    del annotations["hover"]
    with_hover.__annotations__ = {**annotations, **{p.name: p.annotation for p in options}}
    return with_hover
