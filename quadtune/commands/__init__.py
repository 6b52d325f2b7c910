"""One module per subcommand: inputs in, a frozen result out; nothing here prints or plots.

:mod:`quadtune.render` turns the results into JSON, terminal text and HTML, :mod:`quadtune.plots`
into figures, and :mod:`quadtune.cli` wires the three together.
"""
