"""Analysis layer: confidence regions, decisions, votes, early stop and evaluation.

Pure numpy/scipy/pandas: no torch and no rerun, so it is fast, testable and usable from a
notebook on embeddings alone.
"""
