"""Fixed-seed cases whose outputs are stored in ``tests/actions/golden/values.json``.

A change that moves any of these numbers changes what the framework computes: `test_golden.py`
fails, and if the change is meant, ``python tests/actions/golden_cases.py`` rewrites the stored values
(commit them with the change that moved them, and say why).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import torch

GOLDEN = Path(__file__).parent / "golden" / "values.json"


def prise_model_case() -> dict[str, Any]:
    """Stage-I losses and codes of a tiny seeded `PriseModel` on a seeded batch and episode."""
    from prise.actions.prise.network import NetworkSpec, PriseModel

    torch.manual_seed(0)
    spec = NetworkSpec(
        latent_dim=16,
        depth=2,
        heads=2,
        dropout=0.0,
        num_codes=6,
        code_dim=8,
        restart_dead_codes=False,
        decoder_hidden=256,
    )
    model = PriseModel(
        {"state": (5,), "rgb": (16, 16, 3)},
        action_dim=3,
        task_emb_dim=4,
        history=3,
        spec=NetworkSpec(**{**spec.to_dict(), "encoders": {"state": "mlp", "rgb": "drq"}}),
    )
    g = torch.Generator().manual_seed(1)
    with torch.no_grad():  # codes spread at the scale of the queries, so that several are used
        model.quantizer.codebook.weight.copy_(torch.randn(6, 8, generator=g) * 0.3)
    b, steps = 4, 5  # T = 3 history steps + K = 2 dynamics steps
    batch = {
        "obs": {
            "state": torch.randn(b, steps, 5, generator=g),
            "rgb": torch.randint(0, 256, (b, steps, 16, 16, 3), generator=g, dtype=torch.uint8),
        },
        "actions": torch.rand(b, 3, 3, generator=g) * 2 - 1,
        "valid": torch.tensor(
            [[True, True, True], [True, True, False], [True, True, True], [True, False, False]]
        ),
        "task_emb": torch.randn(b, 4, generator=g),
    }
    model.train()
    out = model.pretrain_losses(batch)
    model.eval()
    episode = {
        "state": torch.randn(7, 5, generator=g),
        "rgb": torch.randint(0, 256, (7, 16, 16, 3), generator=g, dtype=torch.uint8),
    }
    actions, emb = torch.rand(7, 3, generator=g) * 2 - 1, torch.randn(4, generator=g)
    codes = model.step_codes(model.episode_latents(episode, emb), actions)
    return {
        **{k: float(out[k].detach()) for k in ("loss_dyn", "loss_act_decode", "loss_vq")},
        "codes": out["codes"].tolist(),
        "episode_codes": codes.tolist(),
    }


def tokenizer_case() -> dict[str, Any]:
    """BPE vocabulary and both relabelings of a seeded motif corpus."""
    from prise.actions.skill_tokenizer import SkillTokenizer

    rng = np.random.default_rng(0)
    motifs = [rng.integers(0, 10, size=rng.integers(2, 7)) for _ in range(12)]
    corpus = [np.concatenate([motifs[i] for i in rng.integers(0, 12, size=20)])[:60] for _ in range(200)]
    tok = SkillTokenizer.train(corpus, num_codes=10, vocab_size=50, min_frequency=5, max_token_length=8)
    return {
        "tokens": [list(t) for t in tok.tokens],
        "greedy": [tok.relabel(c, "greedy").tolist() for c in corpus[:3]],
        "bpe_first": [tok.relabel(c, "bpe_first").tolist() for c in corpus[:3]],
        "encode": tok.encode(corpus[0]),
    }


CASES = {"prise_model": prise_model_case, "tokenizer": tokenizer_case}


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).parents[2] / "src"))
    values = {name: case() for name, case in CASES.items()}
    GOLDEN.parent.mkdir(exist_ok=True)
    GOLDEN.write_text(json.dumps(values) + "\n")
    print(f"written: {GOLDEN}")
