"""Training, validation and objectives (torch; reads datasets through the pairs cache)."""
