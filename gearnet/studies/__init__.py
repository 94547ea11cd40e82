"""Studies beyond the paper that combine simulation, features and models (e.g. fault-size detectability)."""
