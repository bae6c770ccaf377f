"""Policies, one package each (`prise`: skill tokens, `bc`: raw actions, `act`: action chunks),
with its LightningModule, rollout agent and network; and loading any checkpoint by its class path."""
