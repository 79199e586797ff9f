"""Tables and figures from finished runs (the end of the data flow)."""
