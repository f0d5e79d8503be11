"""Render stage: ``.pov`` files in, PNG frames out.

The POV-Ray runner (:mod:`.povray`) in its sandbox (:mod:`.sandbox`), the
content-hash cache that skips unchanged frames (:mod:`.cache`), and the Dask
backend for frames rendered on other machines (:mod:`.farm`).
"""
