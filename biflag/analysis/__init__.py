"""What the paper's Results section computes: gaits, flows and dipoles, policy maps, the circular stroke."""
