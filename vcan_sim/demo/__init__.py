"""``morca demo``: a scenario flown end to end, its report, trajectory plot and CSV."""
