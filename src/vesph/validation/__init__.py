"""Validation of vesph against references it did not write (docs/validation.md)."""
