"""The annotation page: an HTTP server (on loopback unless asked) beside the embedded Rerun
viewer, and the API it offers the page."""
