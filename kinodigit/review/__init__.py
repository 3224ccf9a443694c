"""The review page: a local web page to seed, correct and re-track landmarks, saving every click at once.

``kinodigit review TRIAL`` serves it (:func:`serve_review`); the page's
logic is thin: the server calls :class:`ReviewStore` (the clicks and their
undoable edit log), :func:`retrack_click` (re-track from a click) and
:func:`flagged_samples` (what to look at), which are plain tested
functions.
"""

from .flags import flagged_samples, read_3d_flags
from .retrack import read_or_empty_tracks, retrack_click, retrack_origin
from .server import ReviewServer, create_app, serve_review
from .store import EDITS_FILE, EDITS_FORMAT_VERSION, UNSEEN, Click, Edit, ReviewStore, StaleEdit

__all__ = [
    "Click",
    "Edit",
    "EDITS_FILE",
    "EDITS_FORMAT_VERSION",
    "ReviewStore",
    "StaleEdit",
    "UNSEEN",
    "ReviewServer",
    "create_app",
    "flagged_samples",
    "read_3d_flags",
    "read_or_empty_tracks",
    "retrack_click",
    "retrack_origin",
    "serve_review",
]
