"""One module per subcommand: inputs in, a frozen result out; nothing here prints or plots.

No command imports another: what two commands share lives in a library below them
(:mod:`quadtune.analysis`, :mod:`quadtune.offboard`, :mod:`quadtune.sim_output`,
:mod:`quadtune.estimate`, :mod:`quadtune.ulog`); an import-linter contract holds it.

:mod:`quadtune.render` turns the results into JSON, terminal text and HTML, :mod:`quadtune.plots`
into figures, and :mod:`quadtune.cli` wires the three together.
"""
