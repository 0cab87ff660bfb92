"""Copy-from plugins the extending guide shows; tests/test_docs.py imports and runs them.

Each module is a plugin (it has ``register(sandbox)``): copy one next to your game and pass
the module to ``Sandbox(plugins=[...])``.  ``windy.toml`` is a scene that names them as files.
"""
