"""Results files -> the paper's tables, rliable's statistics and the figures (`prise-report`)."""
