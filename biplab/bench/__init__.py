"""Benchmarks anyone can rerun: ``python -m biplab.bench`` (what recording costs; see ``__main__``)."""
