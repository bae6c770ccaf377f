"""Instructions are embedded once with all-MiniLM-L6-v2 and cached beside the data."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from prise.data import task_embedding
from prise.data.datamodule import DemoDataModule
from tests.conftest import STATE_TASKS


def test_minilm_embeddings_are_cached(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    texts = ["reach a goal position", "push and close a drawer", "reach a goal position"]
    emb = task_embedding.minilm_embeddings(texts, tmp_path)
    assert emb.shape == (3, task_embedding.MINILM_DIM)
    np.testing.assert_allclose(np.linalg.norm(emb, axis=1), 1.0, atol=1e-5)
    np.testing.assert_array_equal(emb[0], emb[2])
    assert not np.allclose(emb[0], emb[1])
    cache = json.loads((tmp_path / task_embedding.CACHE_NAME).read_text())
    assert sorted(cache) == sorted(set(texts))

    def no_model(texts):
        raise AssertionError("the encoder must not load again for cached instructions")

    monkeypatch.setattr(task_embedding, "_encode_minilm", no_model)
    np.testing.assert_allclose(task_embedding.minilm_embeddings(texts[:2], tmp_path), emb[:2], rtol=1e-6)


def test_onehot_fallback_without_the_lang_extra(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def missing(texts):
        raise ImportError("No module named 'sentence_transformers'")

    monkeypatch.setattr(task_embedding, "_encode_minilm", missing)
    np.testing.assert_array_equal(task_embedding.task_embeddings(["a", "b", "c"], tmp_path), np.eye(3))


def test_datamodule_feeds_task_emb(state_data: Path) -> None:
    dm = DemoDataModule(state_data, STATE_TASKS, batch_size=4, task_embedding="minilm")
    dm.prepare_data()
    assert (state_data / task_embedding.CACHE_NAME).exists()
    batch = next(iter(dm.train_dataloader()))
    assert batch["task_emb"].shape == (4, 384) and dm.task_emb_dim == 384
    emb = dm.task_emb
    assert emb is not None
    for i in range(4):
        np.testing.assert_allclose(batch["task_emb"][i].numpy(), emb[int(batch["task_id"][i])])
