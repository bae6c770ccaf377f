"""The studies as data: MetaWorld scales and methods, the paper's ablations, the tuned choices and
both LIBERO protocols. `prise.study` runs them."""
