"""The errors garnet_viz raises on purpose: one base, ``GarnetVizError``, and a shallow tree.

Each error also subclasses the built-in it stands for (``ValueError``, ``KeyError``,
``FileNotFoundError``), so a caller that catches the built-in still catches it. The command
line turns a ``GarnetVizError`` into one line and exit status 2; anything else is a bug
and keeps its traceback (exit status 1).

The general kinds live here; each layer's own errors live beside the code that raises them
and derive from this base:

- ``UsageError`` (ValueError): a value, or a combination of options, that cannot be used.
- ``UnknownName`` (KeyError): a name the data holds nothing under (a sequence, a video).
- ``MissingFile`` (FileNotFoundError): a file, folder or network the work needs is absent.
- ``UnreadableFile`` (ValueError): a file that is there but cannot be used as what it is.
- ``data.problems.DatabaseError`` (ValueError): the database cannot be used at all.
- ``data.problems.LabelError`` (ValueError): a labels file or edit is invalid;
  ``data.label_store.StaleLabels`` under it: an edit on a version no longer current.
- ``data.frames.FrameError`` (ValueError): a frame file cannot be read.
- ``data.published_maps.PublishedMapError`` (ValueError): a published file is no map.
- ``model.checkpoints.CheckpointMismatch`` (ValueError): a network used with data it was
  not trained for.
- ``model.torch_zip.TorchFileError`` (ValueError): a torch file refused or unreadable.
- ``web.api.RequestError`` (ValueError): a request the page server will not serve.
"""

from __future__ import annotations


class GarnetVizError(Exception):
    """An error garnet_viz raises on purpose: bad input, a bad file, a missing one. Its
    message is one line naming the file, row, option or value."""


class UsageError(GarnetVizError, ValueError):
    """A value, or a combination of options or settings, that cannot be used."""


class UnknownName(GarnetVizError, KeyError):
    """A name the data holds nothing under: a sequence, a video, a garment's bin. As for
    any ``KeyError``, the message is its first argument (``str`` quotes it)."""


class MissingFile(GarnetVizError, FileNotFoundError):
    """A file, folder or network the work needs is not there; the message says which, and
    how to make it where the package can."""


class UnreadableFile(GarnetVizError, ValueError):
    """A file that is there but cannot be used as what it should be; the message names it."""
