"""Runtime maths for ``dentical run``: pure, per-tick functions (wrench compensation, controllers)."""
