"""``upathfinder view``: a local web page to watch planners search and compare predicted with true cf.

``api`` holds the JSON API as plain functions, ``server`` the HTTP side (standard library only), ``static/`` the
page (plain HTML, JS and CSS; nothing is loaded from the network).

Example:
    >>> from upathfinder.view import ViewData, running
    >>> with running(ViewData()) as srv:
    ...     srv.url.startswith("http://127.0.0.1:")
    True
"""

from upathfinder.view.api import MAX_SIDE, ViewData
from upathfinder.view.server import MAX_BODY, ViewServer, make_server, running

__all__ = ["MAX_SIDE", "MAX_BODY", "ViewData", "ViewServer", "make_server", "running"]
