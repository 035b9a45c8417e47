"""Reading a recording back, as the tests check what a viewer would receive."""

import numpy as np
import rerun as rr


def read_rrd(path, recording: str | None = None):
    """A recording of the file (the only one, or the one of that name) as a DataFrame with
    one row per frame and one column per component."""
    reader = rr.chunk.RrdReader(path)
    store = None
    if recording is not None:
        store = next(s for s in reader.recordings() if s.recording_id == recording)
    return reader.stream(store=store).collect().reader(index="frame").to_pandas()


def play_state(path) -> str | None:
    """How the file's blueprint has the viewer start: "paused", "playing", "following",
    or None where it leaves that to the viewer."""
    reader = rr.chunk.RrdReader(path)
    table = reader.stream(store=reader.blueprints()[0]).collect().reader(index=None).to_pandas()
    column = "/time_panel:TimePanelBlueprint:play_state"
    if column not in table or table[column].dropna().empty:
        return None
    return rr.blueprint.components.PlayState(int(table[column].dropna().iloc[-1][0])).name.lower()


def recording_names(path) -> list[str]:
    """The names of the recordings a file holds."""
    return [s.recording_id for s in rr.chunk.RrdReader(path).recordings()]


def values(table, column):
    """The non-null cells of a column, each as a numpy array (points as (n, 2))."""
    return [np.array([np.asarray(x).tolist() for x in v]) for v in table[column].dropna()]
