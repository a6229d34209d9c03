"""One run of a planner on a scenario, and the tables and figures made from such runs."""
