"""Reading a recording back, as the tests check what a viewer would receive."""

import numpy as np
import rerun as rr


def read_rrd(path):
    """The recording as a DataFrame with one row per frame and one column per component."""
    return rr.chunk.RrdReader(path).stream().collect().reader(index="frame").to_pandas()


def values(table, column):
    """The non-null cells of a column, each as a numpy array (points as (n, 2))."""
    return [np.array([np.asarray(x).tolist() for x in v]) for v in table[column].dropna()]
