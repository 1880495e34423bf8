"""The paper's §3 experiments and the gate, as trials of a policy file."""
