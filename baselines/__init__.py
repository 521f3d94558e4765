"""Classical baselines (ORCA, CADRL) behind the evaluation policy interface."""
