"""The pygame demo: ``python -m demo``."""
