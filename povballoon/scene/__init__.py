"""Scene stage: a frame's balloons, fingers and shreds as POV-Ray text.

:mod:`.build` composes the stages below it into one frame (timeline → sweep →
deformations → appearance → views); :mod:`.emit` and :mod:`.shreds` turn
views into text through the Jinja templates; :mod:`.povtext` formats big
arrays.  Deterministic: the same storyboard gives byte-identical text.
"""
