"""The editor stage: a local web page to shape balloons (thesis 3.1.2 and 5.1).

    povballoon edit SPEC.yaml [--port N] [--no-browser]

``server`` (Starlette on uvicorn, 127.0.0.1 only, token + Host/Origin checks),
``api`` (thin answers from the compiler's own stage functions), ``document``
(the storyboard text, edited in place so only edited numbers change), and the
page in ``static/`` (no library, nothing fetched from outside).
"""

from .server import serve

__all__ = ["serve"]
