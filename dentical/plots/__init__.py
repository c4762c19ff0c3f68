"""PNG figures of dentical's results: run logs, replays and experiments (matplotlib, Agg).

A layer of its own between ``runtime`` and ``commands``: plotting functions take results and
arrays (SI), draw them, and write the PNG atomically through :func:`save_png`. matplotlib is
imported only inside these modules, so the CLI starts without it.
"""
