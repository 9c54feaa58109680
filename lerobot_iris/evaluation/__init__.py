"""The paper's experiments in simulation: the compared methods, seeded rollouts that record what the metrics need,
and the reports (tables, plots, videos) of ``iris-benchmark``."""
