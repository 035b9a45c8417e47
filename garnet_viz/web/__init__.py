"""The annotation page: a loopback HTTP server beside the embedded Rerun viewer."""
