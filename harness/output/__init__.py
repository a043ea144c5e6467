"""What runs leave behind: output folders, .npz arrays and JSON summaries, Rerun recordings."""
