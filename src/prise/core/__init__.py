"""What data, environments and models agree on, importing none of them: named task sets, which
way up an image is, how observation keys are chosen, and how per-task seeds are derived."""
