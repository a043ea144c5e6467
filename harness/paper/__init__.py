"""The paper's own simulation (section 4): the runs, Figures 4 to 12 and the summary of what reproduces."""
