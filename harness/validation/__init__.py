"""The main job: every plant x scheme x damping, agreement checks against the FE plant, the
report and the golden regression values."""
