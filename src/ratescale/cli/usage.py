"""Usage errors that name their command, so that click prints the usage line with them.

Click's option parser raises some usage errors without a context (``--size`` at the end of
the line: "Option '--size' requires an argument."); click then prints the error line alone,
without the usage line and the ``--help`` hint it prints for every other usage error.
"""

from __future__ import annotations

import typer
from typer.core import TyperGroup


def _usage_error_class() -> type:
    # The UsageError of the click that typer raises (vendored as typer._click in recent typer,
    # the click package in older ones); typer.BadParameter, public in both, derives from it.
    return next(c for c in typer.BadParameter.__mro__ if c.__name__ == "UsageError")


UsageError = _usage_error_class()


class UsageGroup(TyperGroup):
    """A command group that gives its own and its sub-commands' usage errors a context."""

    def parse_args(self, ctx, args):
        try:
            return super().parse_args(ctx, args)
        except UsageError as err:
            _attach(err, ctx)
            raise

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except UsageError as err:
            if err.ctx is None and ctx.invoked_subcommand is not None:
                _attach(err, _sub_context(self, ctx))
            raise


def _sub_context(group: TyperGroup, ctx):
    """The context of the sub-command being parsed: enough for its usage line and help hint."""
    command = group.get_command(ctx, ctx.invoked_subcommand)
    return command.context_class(command, info_name=ctx.invoked_subcommand, parent=ctx)


def _attach(err, ctx) -> None:
    if err.ctx is None:
        err.ctx, err.cmd = ctx, ctx.command
