"""Residual-VQ chunk codes with VQ-BeT's offset head (Lee et al., 2024)."""
