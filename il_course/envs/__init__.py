"""Placeholder: the cart environments are being written (see issue 3)."""


def register_envs() -> None:
    """Register the course's environments with gymnasium (guarded against re-registration)."""
