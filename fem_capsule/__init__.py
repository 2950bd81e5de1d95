"""fem_capsule package."""
