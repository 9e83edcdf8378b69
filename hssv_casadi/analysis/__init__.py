"""Analysis on matrices and results: linearisation, trim, placement, stability."""
