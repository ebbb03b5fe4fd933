"""Top layer of rotrack: experiments, events, the stability model, rerun, CLI."""
