"""Bundled missions (data only): each folder holds order.toml, its buildings and a README."""
