"""Lightning callbacks: stage II (`SkillTokenization`), `RolloutEvaluation` and the plots."""
