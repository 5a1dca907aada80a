"""giant_bench sections that exercise several packages together (planner, tracker, train, e2e)."""
