"""``python -m quadtune.cli``: the ``quadtune`` command."""

from quadtune.cli.app import main

main()
