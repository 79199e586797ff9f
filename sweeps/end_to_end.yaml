# The paper's end-to-end comparison: EneAD against Auto, Sparse, Quantize, Distill and
# EcoFusion, and the Oracle, one job per framework (joblib launcher, 2 workers), each in
# <sweep dir>/<framework>/. The inputs (policies, classifier, dictionary) are overrides:
#   python -m enead.sweep end_to_end end_to_end.policies.enead=... end_to_end.policies.rpdqn=... \
#       end_to_end.classifier.checkpoint=... end_to_end.env.perception.dictionary=...
# `make reproduce` passes its own stages' outputs; `python -m enead.report RUN_DIR` compares.
experiment: end_to_end
overrides:
  # EneAD first: its job is the longest (the classifier runs in the loop), and started last
  # it would run alone while the other worker idles
  - framework=enead,oracle,auto,sparse,quantize,distill,ecofusion
  - hydra/launcher=local        # joblib, 2 workers (conf/hydra/launcher/local.yaml)
  - hydra.sweep.subdir=${end_to_end.framework.name}
