"""Benchmarks as library code: what the ``hexplan bench ...`` commands compute, callable from Python."""
