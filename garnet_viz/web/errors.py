"""The refusals of the page's server: a ``RequestError`` carries the HTTP status of its
answer and says why (kept apart from the API's calls, so that the server's parts that
only check requests load nothing of the pipeline)."""

from __future__ import annotations

from http import HTTPStatus

from garnet_viz.errors import GarnetVizError


class RequestError(GarnetVizError, ValueError):
    """A request the server cannot read or will not serve; ``status`` is its HTTP answer
    and the message says why."""

    def __init__(self, status: HTTPStatus, reason: str) -> None:
        super().__init__(reason)
        self.status = status


def bad(reason: str) -> RequestError:
    """A 400 answer saying ``reason``."""
    return RequestError(HTTPStatus.BAD_REQUEST, reason)
