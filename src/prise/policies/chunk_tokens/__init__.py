"""Policies over a chunk representation's tokens (FAST, bins): an autoregressive token decoder on
the frozen stage-I encoder, its chunks played open loop."""
