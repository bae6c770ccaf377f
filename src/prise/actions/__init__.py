"""Action representations: how continuous actions become the targets a policy learns and back.
Each representation is a package here; `prise` is PRISE's (state-conditioned VQ codes + BPE)."""
