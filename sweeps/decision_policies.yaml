# The two trained policies the end-to-end comparison drives with: EneAD's (EneAD, Oracle) and
# RP-DQN's (Auto and the other baselines, as in the paper), trained side by side with the
# joblib launcher (2 workers; each job steps its environment in its own process instead of a
# collector process, so the two jobs fill the 2 cores). Job folders are named by agent:
# <sweep dir>/enead/, <sweep dir>/rpdqn/.
#   python -m enead.sweep decision_policies [+smoke=ci] [more overrides]
experiment: decision
overrides:
  - agent=enead,rpdqn
  - hydra/launcher=local        # joblib, 2 workers (conf/hydra/launcher/local.yaml)
  - decision.training.collector_process=false
  - decision.eval_workers=1
  - hydra.sweep.subdir=${decision.agent.name}
