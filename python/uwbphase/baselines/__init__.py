"""Amplitude-only baselines the paper compares against."""

from .giurea import GiureaConfig, GiureaDetector

__all__ = ["GiureaConfig", "GiureaDetector"]
