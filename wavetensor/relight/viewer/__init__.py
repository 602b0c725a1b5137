"""Interactive relighting viewer (placeholder during development)."""
__all__ = []
