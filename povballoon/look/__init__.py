"""Appearance stage: how the skin looks at a frame.

Thinning (lighter, clearer where the rubber stretches), view-dependent
transparency, per-region colours (:mod:`.appearance`), and the images the
scene uses — decals, text captions and backgrounds rendered with a CJK font
(:mod:`.textures`).  Takes skins and materials, returns palettes and PNG bytes;
knows nothing of POV-Ray syntax.
"""
