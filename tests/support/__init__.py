"""What the tests (and bench/) share: independent references, case builders and generators.

A plain package, not conftest: tests import it as `support.X` (pytest puts tests/ on sys.path,
`pythonpath = ["tests"]` in pyproject.toml); a bench script that needs it adds tests/ to sys.path
in one stated line (`sys.path.insert(0, str(ROOT / "tests"))  # tests/support`). Nothing here
imports bench/ or scripts/, and src/rmm imports none of it.
"""
