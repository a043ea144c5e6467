"""Closing the loop: the runner that steps any plant against the digital controller, the modal
projection of every plant onto the design modes, and the sampled loop with a plant-side input delay."""
