"""Matplotlib figures (Agg canvas, no pyplot state): functions that return Figures."""
