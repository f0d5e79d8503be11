"""Output stage: what leaves povballoon for people and other tools.

Animated GIF, MP4, contact sheet and onion skin from the rendered frames
(:mod:`.animate`); meshes for other programs: OBJ + MTL (:mod:`.export`), glTF binary
(:mod:`.gltf`), both in right-handed coordinates (:mod:`.interchange`).
"""
