"""Shared plotting: the figures' style, paths with magnified error, toolpath plots (PNG files)."""
