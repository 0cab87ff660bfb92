"""File formats: saves, PNG maps and screenshots, atomic writes."""
