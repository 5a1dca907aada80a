"""giant_bench: one JSON object with every benchmark section of the stack."""
