"""Running a study's plan: many `prise fit` runs in order, resumable, shared by several processes,
archived to results/ (`prise-study`)."""
