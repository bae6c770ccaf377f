"""PRISE stage III (Zheng et al., ICML 2024, Sec. 4.3): a policy over skill tokens on a stage-I
checkpoint (`SkillPolicy`, multitask and few-shot), its rollout agent and its diagnosis."""
