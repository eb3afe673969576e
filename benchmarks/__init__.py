"""Offline benchmarks (not collected by pytest): python -m benchmarks.offline."""
