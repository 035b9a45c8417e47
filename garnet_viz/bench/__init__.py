"""``garnet-viz bench``: the project's speed figures, measured in one run, written as JSON.

Each figure records its unit, median, min, max, repeats and input sizes; the document
records the machine and versions. Timings belong here, never in unit tests. One module per
area: the simulator, the network, the analysis, the live path, recorded bags, the served
viewer, the app as a user runs it and the workbench in a browser; ``run`` puts them
together.
"""

# what ``bench --only`` may pick: the runs a user would start
PARTS = ("app", "browser", "first-run")
