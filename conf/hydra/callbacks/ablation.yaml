# @package hydra.callbacks
# An ablation of a decision multirun: each variant (the overrides that vary across the sweep,
# without seed=) against the baseline variant, paired by training seed, band, route and
# episode seed, with 95 % intervals: <sweep dir>/ablation.md and .json
# (enead.report.ablation; the same as `python -m enead.report.ablation DIR --baseline ...`).
ablation:
  _target_: enead.report.ablation.AblationTable
  baseline: ???
