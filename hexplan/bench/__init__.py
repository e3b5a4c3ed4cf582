"""What the ``hexplan bench ...`` commands measure, one module per benchmark, callable from Python.

Each returns plain data (dicts and lists of numbers and names); the commands in
:mod:`hexplan.cli.commands` parse their options and print it. ``defaults`` holds their default
settings without importing numpy (the CLI reads them at start-up).
"""
