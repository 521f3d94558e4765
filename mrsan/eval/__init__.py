"""Evaluation: policy interface and registry, test suites, metrics, tables, plots."""
