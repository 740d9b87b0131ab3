"""Reproductions of the report's simulations, one module per figure group.

Each study is a module with ``run(out_dir, *, quick=False)`` and a ``main()`` guard; tests run
them with ``quick=True``.  Added by later capabilities.
"""
