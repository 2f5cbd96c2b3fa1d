"""Antrum for scripts: `antrum.client`, the Python client of the lab service (backend/)."""
