"""Moved to :mod:`plugins.c3d_ingest._points`; this name stays for the cross-check test that imports it."""

from plugins.c3d_ingest._points import read_points

__all__ = ["read_points"]
