"""Evaluation: episodes through the same cores the nodes use, the paper's metrics, the table."""
