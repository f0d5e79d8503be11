"""Output stage: what leaves povballoon for people and other tools.

Animated GIF, MP4, contact sheet and onion skin from the rendered frames
(:mod:`.animate`); meshes for other programs (:mod:`.export`).
"""
