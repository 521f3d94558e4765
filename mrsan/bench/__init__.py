"""Benchmarks behind ``mrsan bench``: each writes JSON into results/bench/."""
