"""`DemoDataModule`: LIBERO HDF5 and generated MetaWorld demos through one reader."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import lightning.pytorch as pl
import numpy as np
from torch.utils.data import DataLoader

from prise.core.config_error import ConfigError
from prise.core.eval_task import EvalTask
from prise.core.phase_clock import RUN_CLOCK
from prise.core.seeding import task_rng
from prise.data.augmentation import WindowAugmentation
from prise.data.demo_dataset import (
    DemoEpisodeDataset,
    DemoWindowDataset,
    EpisodeRef,
    StepIndexDataset,
    identity_collate,
)
from prise.data.demo_file import DemoFileError, read_instruction
from prise.data.demo_reader import DemoReader
from prise.data.folder_formats import demo_folder_of
from prise.data.resumable_loader import ResumableDataLoader, ResumableRandomSampler
from prise.data.task_embedding import TaskEmbeddingKind, task_embeddings
from prise.data.task_files import resolve_task_files


def split_episodes(
    num_episodes: int, val_fraction: float, seed: int, task: str
) -> tuple[list[int], list[int]]:
    """Disjoint train/val episode indices of one task; at least one episode stays in train."""
    if not 0.0 <= val_fraction < 1.0:
        raise ValueError(f"val_fraction must be in [0, 1), got {val_fraction}")
    order = task_rng(seed, task).permutation(num_episodes)
    n_val = min(int(round(val_fraction * num_episodes)), num_episodes - 1)
    return sorted(order[n_val:].tolist()), sorted(order[:n_val].tolist())


def _check_settings(
    batch_size: int, history: int, future: int, val_fraction: float, max_demos: int | None, workers: int
) -> None:
    """Refuse settings that cannot work, naming the option, before any file is opened."""
    bad = [
        ("batch_size", batch_size, batch_size >= 1, "an integer >= 1"),
        ("history", history, history >= 1, "an integer >= 1 (the paper's 10)"),
        ("future", future, future >= 0, "an integer >= 0 (the paper's K = 3)"),
        (
            "val_fraction",
            val_fraction,
            0.0 <= val_fraction < 1.0,
            "a fraction in [0, 1): some demos must train",
        ),
        ("max_demos_per_task", max_demos, max_demos is None or max_demos >= 1, "null or an integer >= 1"),
        ("num_workers", workers, workers >= 0, "an integer >= 0"),
    ]
    for name, value, ok, expected in bad:
        if not ok:
            raise ConfigError(f"data.init_args.{name}={value}: expected {expected}")


class DemoDataModule(pl.LightningDataModule):
    """Training windows from one ``{task}_demo.hdf5`` file per task, in LIBERO's layout.

    Real LIBERO-90 / LIBERO-10 downloads and files made by ``prise-data metaworld`` load alike.
    The train/val split is by episode, per task. Image augmentation runs on the training device,
    batch-wise, with one draw per window shared by all its frames.

    Args:
        data_dir: folder with the demo files (LIBERO suites may sit in sub-folders named after them),
            or a LeRobotDataset (a folder with ``meta/info.json``), converted once into demo files
            in a cache (`prise.data.folder_formats`; ``$PRISE_CACHE_DIR``, default ~/.cache/prise).
        tasks: task names (file stems without ``_demo.hdf5``), suites (``mt45``, ``mt50``,
            ``heldout5``, ``libero_90``, ``libero_10``) or ``all`` (every file in ``data_dir``).
        max_demos_per_task: use only N demos of each task (5 for the paper's few-shot protocol);
            ``None`` uses all.
        demo_seed: which N (`DemoReader`): ``None``, the first N; an integer, N drawn at random
            from each file's demos under this seed (the study passes each run's training seed, so
            every seed few-shots on its own 5 demos of a larger pool, as the authors' runs do).
        history: ``T``, observation steps behind each latent state (the paper uses 10).
        future: ``K``, dynamics steps rolled forward; windows carry ``K`` extra steps (paper: 3).
        obs_keys: model key -> file key under ``obs/``, or a list of low-dim keys to concatenate
            (LIBERO proprio: ``[gripper_states, joint_states]``). ``None`` keeps all keys as named.
        batch_size: windows per batch (per device under DDP).
        num_workers: DataLoader worker processes.
        val_fraction: share of each task's episodes held out for validation (0 disables it).
        seed: seed of the episode split.
        cache_images: keep decoded images in memory (fast; mind the size of pixel datasets).
        shift_pad: random-shift augmentation, at most this many pixels each way (0 disables it;
            default 2, the authors' MetaWorld shift; their LIBERO shift is 4).
        color_jitter: brightness/contrast jitter strength (0 disables it).
        task_embedding: ``minilm`` (all-MiniLM-L6-v2 of the instruction, cached beside the data),
            ``onehot`` (task id; does not transfer to unseen tasks) or ``none`` (no task token, as
            the paper's MetaWorld models).
        pin_memory: pin batches for faster host-to-GPU copies.
    """

    def __init__(
        self,
        data_dir: str | Path = "data/metaworld",
        tasks: Sequence[str] = ("mt45",),
        max_demos_per_task: int | None = None,
        history: int = 10,
        future: int = 3,
        obs_keys: Mapping[str, str | list[str]] | None = None,
        batch_size: int = 64,
        num_workers: int = 0,
        val_fraction: float = 0.1,
        seed: int = 0,
        cache_images: bool = False,
        shift_pad: int = 2,
        color_jitter: float = 0.0,
        task_embedding: TaskEmbeddingKind = "minilm",
        pin_memory: bool = False,
        demo_seed: int | None = None,
    ) -> None:
        super().__init__()
        _check_settings(batch_size, history, future, val_fraction, max_demos_per_task, num_workers)
        # Plain types only in hyperparameters: checkpoints must load with torch's weights_only.
        data_dir = str(data_dir)
        tasks = [tasks] if isinstance(tasks, str) else list(tasks)
        obs_keys = (
            {k: (v if isinstance(v, str) else list(v)) for k, v in obs_keys.items()} if obs_keys else None
        )
        self.save_hyperparameters()
        self.data_dir = Path(data_dir)
        self.tasks = list(tasks)
        self.max_demos_per_task = max_demos_per_task
        self.demo_seed = demo_seed
        self.history, self.future = history, future
        self.obs_keys = dict(obs_keys) if obs_keys is not None else None
        self.batch_size, self.num_workers = batch_size, num_workers
        self.val_fraction, self.seed = val_fraction, seed
        self.cache_images, self.pin_memory = cache_images, pin_memory
        self.task_embedding = task_embedding
        self.augmentation = WindowAugmentation(pad=shift_pad, color_jitter=color_jitter)
        self.readers: list[DemoReader] | None = None
        self.train_episodes: list[EpisodeRef] = []
        self.val_episodes: list[EpisodeRef] = []
        self.task_emb: np.ndarray | None = None
        self.step_indices_only = False  # see `serve_step_indices`

    def serve_step_indices(self) -> None:
        """From now on serve ``{"task_id", "episode", "step"}`` batches without observations, for a
        model that caches what it needs per step (stage III with cached latents)."""
        self.step_indices_only = True

    @property
    def augments(self) -> bool:
        """Whether training batches are augmented (then per-step latents change every epoch)."""
        return bool(self.augmentation.pad or self.augmentation.color_jitter) and bool(self.image_keys)

    @property
    def demo_dir(self) -> Path:
        """The folder the demo files are read from: ``data_dir``, or its converted cache when
        ``data_dir`` is a dataset in another layout (a LeRobotDataset)."""
        return demo_folder_of(self.data_dir)

    def prepare_data(self) -> None:
        """Convert a foreign layout and embed the instructions once (rank 0), so every rank then
        reads the caches."""
        demo_dir = self.demo_dir
        files = resolve_task_files(self.tasks, demo_dir)
        task_embeddings([read_instruction(f) for f in files], demo_dir, self.task_embedding)

    def setup(self, stage: str | None = None) -> None:
        if self.readers is not None:
            return
        with RUN_CLOCK.measure("data/load"):
            self._load()

    def _load(self) -> None:
        demo_dir = self.demo_dir
        files = resolve_task_files(self.tasks, demo_dir)
        self.readers = [
            DemoReader(f, self.obs_keys, self.max_demos_per_task, self.cache_images, self.demo_seed)
            for f in files
        ]
        self.task_emb = task_embeddings([r.language for r in self.readers], demo_dir, self.task_embedding)
        first = self.readers[0]
        first_shapes = first.obs_shapes()
        for r in self.readers[1:]:
            if r.action_dim != first.action_dim:
                raise DemoFileError(
                    r.path,
                    f"{r.action_dim}-d actions, but {first.path} has {first.action_dim}-d",
                    key="actions",
                )
            shapes = r.obs_shapes()
            for key in shapes:
                if shapes[key] != first_shapes.get(key):
                    raise DemoFileError(
                        r.path,
                        f"observation {key!r} of shape {shapes[key]}, but {first.path} has "
                        f"{first_shapes.get(key)}; files of one run need one layout",
                        key=f"obs/{key}",
                    )
        self.train_episodes, self.val_episodes = [], []
        for i, r in enumerate(self.readers):
            train, val = split_episodes(r.num_episodes, self.val_fraction, self.seed, r.task)
            self.train_episodes += [(i, e) for e in train]
            self.val_episodes += [(i, e) for e in val]

    def _readers(self) -> list[DemoReader]:
        if self.readers is None:
            self.setup()
        assert self.readers is not None
        return self.readers

    # What models need to build themselves, and to be evaluated without these files.
    @property
    def data_spec(self) -> dict[str, Any]:
        """What a model must know of its data, as plain types (saved in its hyperparameters;
        `prise` links it into the model's ``data_spec``)."""
        return {
            "obs_shapes": {k: list(v) for k, v in self.obs_shapes.items()},
            "action_dim": int(self.action_dim),
            "task_emb_dim": int(self.task_emb_dim),
            "history": int(self.history),
            "future": int(self.future),
            "tasks": list(self.task_names),
        }

    def eval_tasks(self) -> list[EvalTask]:
        """Each task's environment spec and embedding, kept in checkpoints for rollouts."""
        readers = self._readers()
        assert self.task_emb is not None
        return [
            EvalTask(r.task, dict(r.env_args), dict(r.obs_keys), tuple(float(x) for x in self.task_emb[i]))
            for i, r in enumerate(readers)
        ]

    @property
    def task_names(self) -> list[str]:
        return [r.task for r in self._readers()]

    @property
    def instructions(self) -> list[str]:
        return [r.language for r in self._readers()]

    @property
    def action_dim(self) -> int:
        return self._readers()[0].action_dim

    @property
    def obs_shapes(self) -> dict[str, tuple[int, ...]]:
        return self._readers()[0].obs_shapes()

    @property
    def image_keys(self) -> set[str]:
        return self._readers()[0].image_keys

    @property
    def task_emb_dim(self) -> int:
        self._readers()
        assert self.task_emb is not None
        return int(self.task_emb.shape[1])

    def windows(self, split: str = "train") -> DemoWindowDataset:
        """The window dataset of ``split`` (``train`` or ``val``)."""
        episodes = self._episodes(split)
        assert self.task_emb is not None
        return DemoWindowDataset(self._readers(), episodes, self.history, self.future, self.task_emb)

    def episodes(self, split: str = "train") -> DemoEpisodeDataset:
        """Whole, unaugmented episodes of ``split`` (for stage II tokenization)."""
        episodes = self._episodes(split)
        assert self.task_emb is not None
        return DemoEpisodeDataset(self._readers(), episodes, self.task_emb)

    def _episodes(self, split: str) -> list[EpisodeRef]:
        self._readers()
        if split not in ("train", "val"):
            raise ValueError(f"split must be 'train' or 'val', got {split!r}")
        return self.train_episodes if split == "train" else self.val_episodes

    def _loader(self, split: str, shuffle: bool) -> DataLoader:
        dataset = StepIndexDataset(self.windows(split)) if self.step_indices_only else self.windows(split)
        workers = 0 if self.step_indices_only else self.num_workers
        # shuffled: a loader whose epoch a mid-epoch checkpoint resumes exactly (`resumable_loader`)
        loader_class: type[DataLoader] = ResumableDataLoader if shuffle else DataLoader
        order = {"sampler": ResumableRandomSampler(dataset)} if shuffle else {}
        loader = loader_class(
            dataset,
            batch_size=self.batch_size,
            collate_fn=identity_collate,  # `DemoWindowDataset.__getitems__` builds whole batches
            num_workers=workers,
            pin_memory=self.pin_memory and not self.step_indices_only,
            persistent_workers=workers > 0,
            drop_last=False,
            **order,
        )
        trainer = getattr(self, "trainer", None)
        if isinstance(loader, ResumableDataLoader) and trainer is not None:
            loader.batches_done = lambda: trainer.fit_loop.epoch_loop.batch_progress.current.processed
            loader.epoch_batches = lambda: trainer.num_training_batches
        return loader

    def train_dataloader(self) -> DataLoader:
        return self._loader("train", shuffle=True)

    def val_dataloader(self) -> DataLoader | list:
        if self.val_episodes:
            return self._loader("val", shuffle=False)
        trainer = getattr(self, "trainer", None)
        if trainer is not None and trainer.state.fn == "validate":
            # `prise validate` must run its loop (rollout callbacks hook into it) even when every
            # demo went to training, as in the 5-shot protocol: validate on the training windows.
            return self._loader("train", shuffle=False)
        return []

    def on_after_batch_transfer(self, batch: Any, dataloader_idx: int) -> Any:
        """Augment image observations of training batches, on the device they landed on."""
        trainer = getattr(self, "trainer", None)
        if trainer is not None and trainer.training and isinstance(batch, dict) and "obs" in batch:
            for key in self.image_keys:
                if key in batch["obs"]:
                    batch["obs"][key] = self.augmentation(batch["obs"][key])
        return batch
