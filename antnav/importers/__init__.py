"""Importers of third-party logs (CARMEN)."""
