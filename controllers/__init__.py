"""The controller: observer + LQR design of the paper's schemes, the digital runtime controller,
and closed-loop analysis (poles, margins, energies)."""
