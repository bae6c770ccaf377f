"""FAST (Pertsch et al., 2025): an action chunk's DCT, scaled and rounded, compressed with BPE."""
