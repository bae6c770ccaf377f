"""PRISE's action representation (Zheng et al., ICML 2024): stage I learns the state encoder, the
action quantizer and the decoder psi (`PriseModel`, `PrisePretraining`); stage II compresses code
sequences with BPE into skill tokens (`SkillTokenizer`); a stage-I checkpoint carries both."""
