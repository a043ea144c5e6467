"""Closing the loop: a scenario, the runner that steps any plant against the digital controller,
and the modal projection of every plant onto the design modes."""
