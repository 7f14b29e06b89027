"""`vrobot replay`: recorded sessions re-driven on simulated time, and their summaries."""
