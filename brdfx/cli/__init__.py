"""The brdfx command: the only place that prints, draws progress and assigns exit codes."""
