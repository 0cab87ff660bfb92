"""Examples from docs/extending.md; tests/test_docs.py imports and runs them."""
