# @package _global_
# End-to-end evaluation (paper: "End-to-end Evaluation"): one compared framework on the
# decision experiment's test routes:
#   python -m enead.train +experiment=end_to_end framework=auto|sparse|quantize|distill|ecofusion|enead|oracle \
#       end_to_end.policies.enead=RUN/policy.pt end_to_end.policies.rpdqn=RUN/policy.pt \
#       end_to_end.classifier.checkpoint=RUN/checkpoints/last.ckpt \
#       end_to_end.env.perception.dictionary=SWEEP/dictionary.yaml
# `python -m enead.sweep end_to_end` runs all of them; `make reproduce` wires the inputs.
defaults:
  - /framework: enead
  - /env@end_to_end.env: paper

task_name: end_to_end_${end_to_end.framework.name}
task: enead.pipeline.experiment
sweep_metrics: [test.overall.ene_p, test.overall.ene_d, test.overall.ttc_r]

end_to_end:
  env:
    perception:
      # true levels: each route's kind's, from the levels artefact (levels.file) or cut from
      # this dataset: the levels the classifier learnt and the tuner tuned (the Oracle's, and
      # what EneAD's in-loop accuracy is measured on)
      dataset: {count: 640, duration_s: 20.0}   # +experiment=scenarios' dataset (cached)
      dataset_seed: ${seed}
      # every frame's perception scored against the truth (vehicle NDS per episode): does a
      # configuration meet the requirement it was picked for, in the loop?
      score_nds: true
  policies: {enead: null, rpdqn: null, pdqn: null, pddpg: null}   # agent -> policy.pt
  classifier:
    checkpoint: null
    rate_hz: 1.0        # one classification per second of driving (Ene-Q in metrics.json)
    vote_window: 5      # the level is the most frequent of the last 5 decisions (hysteresis)
  repeats: 3            # each test route three times, with different perception noise
  eval_workers: 1       # the sweep runs two frameworks at once (2 cores)
