"""Placeholder: assertion helpers for test cells (being written)."""
