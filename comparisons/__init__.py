"""comparisons package."""
