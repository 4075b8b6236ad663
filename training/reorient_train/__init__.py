"""Training package for the reorient project."""
