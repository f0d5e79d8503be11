"""Inverse design: the rest shape that inflates into the balloon you drew.

    sensitivity.py  the equilibrium's tangent and adjoint in the rest positions
    target.py       closest points between a skin and a triangle mesh, both ways
    shape.py        the designed keyframes as parameters, and their swept skin
    optimise.py     Levenberg-Marquardt on the keyframes through the inflation
    inverse.py      first guess, rounds of optimisation, keyframes added where it misses
    write.py        the designed storyboard: the target's text with one balloon spliced
    command.py      ``povballoon design``: design, check the last frame as a render would, write
"""
