"""The harness: closing the loop against any plant, validation, sweeps, the paper's reproduction,
recordings, and the command line (python -m harness)."""
