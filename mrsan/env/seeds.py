"""Disjoint case-seed ranges: training draws below ``TRAIN_SEED_LIMIT``; validation and test
suites use their own fixed ranges above it, so no test case is ever trained on."""

TRAIN_SEED_LIMIT = 2**30
VALIDATION_SEED_BASE = 2**30
TEST_SEED_BASE = 2**30 + 2**29
SUITE_SPAN = 2**20  # seeds reserved per suite (per configuration)
