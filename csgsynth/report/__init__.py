"""Reports of benchmark results: markdown tables, PNG plots, a self-contained HTML page."""
