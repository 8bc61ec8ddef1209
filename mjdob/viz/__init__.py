"""Plots (matplotlib) and 3D views (meshcat)."""
