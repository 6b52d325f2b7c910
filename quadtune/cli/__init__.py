"""The ``quadtune`` command line: parse arguments, call :mod:`quadtune.commands`, render.

:mod:`.app` is the command group and its one error funnel; ``quadtune.cli.NAME`` is the
command NAME (loaded when it runs); :mod:`.options` and :mod:`.progress` are what the commands
share.
"""

from quadtune.cli.app import app, main

__all__ = ["app", "main"]
