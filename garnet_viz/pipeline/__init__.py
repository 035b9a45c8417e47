"""The steps the commands share, above the layers: open a database, train, embed,
evaluate, build views, relabel, run live, measure. Plain functions taking keywords, so
that the command line, app.py and a notebook run the same code."""
