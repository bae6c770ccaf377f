"""ACT (Zhao et al., RSS 2023), the paper's chunking baseline: a CVAE over k-step action chunks and
temporal ensembling at rollout, from scratch or on PRISE's pretrained encoder."""
