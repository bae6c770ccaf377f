"""Console entries, each thin: `prise` (`main`: fit, validate, test, eval, tokenize, diagnose),
`prise-data`, `prise-study` and `prise-report`. Nothing imports from here but the entries."""
