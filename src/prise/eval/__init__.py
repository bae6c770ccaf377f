"""Evaluation as plain functions and types: roll an agent out on tasks (`evaluate`), and the
results schema every writer and reader of ``results.json`` shares (`ResultsFile`)."""
