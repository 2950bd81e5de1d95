"""Dynamics: the capsule model (membrane forces → single layer → velocity), integrators, run loop."""
