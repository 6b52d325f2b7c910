"""PX4 ULog reading (every PX4 version in the shared samples), writing and segmentation.

Uses pyulog, pandas and numpy; the numerical work on the arrays lives in :mod:`quadtune.core`.
"""
