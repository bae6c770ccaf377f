"""FSQ chunk codes (after QueST, Mete et al., 2024): a causal encoder of an action chunk into a
few finite-scalar-quantized codes, and a decoder of the codes on the state z_t."""
