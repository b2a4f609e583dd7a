"""Click groups of graspkit's command line."""

from __future__ import annotations

import click
from typer.core import TyperGroup


class FlagGroup(TyperGroup):
    """A Typer group whose unset flags are False. Why: Typer 0.29 coerces every parameter value that is not already
    a bool with a pydantic TypeAdapter, and the flags it adds itself (--help, --install-completion,
    --show-completion) are None when not given, so their first processing imports pydantic (0.13 s of CPU, a third
    of `graspkit CMD --help`). An unset flag is False, as in click, and needs no coercing."""

    def get_params(self, ctx: click.Context) -> list[click.Parameter]:
        params = super().get_params(ctx)
        for p in params:
            if getattr(p, "is_flag", False) and p.default is None and getattr(p.type_descriptor, "annotation", None) is bool:
                p.default = False
        return params
