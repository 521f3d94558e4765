"""Experiment grids: methods × configurations × seeds × hyperparameters, run locally or on Ray."""
