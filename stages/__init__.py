"""One module per pipeline stage: a pure function from inputs and params to an artifact."""
