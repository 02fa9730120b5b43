"""Helpers shared by the test folders: the engine's room and doubles, synthetic results folders, simulated logs.

Imported as `support.<module>` from every test folder: tests/ is on sys.path (pyproject's pytest `pythonpath`),
and a subprocess that needs them is given tests/ in its PYTHONPATH (support.engine.cli_env). The modules with
fixtures are named in tests/conftest.py's pytest_plugins, so a fixture is found wherever a test lives.
"""
