"""The physics rules as kernels: each rule written once as a scalar twin, run as is,
compiled by numba, or as its numpy fallback held to the twin by tests."""
