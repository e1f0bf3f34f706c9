"""Example mrsim plugins (see the README next to pyproject.toml)."""
