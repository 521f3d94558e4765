"""SB3 features extractors, one per file."""
