# EneAD's one entry point: python -m enead.train +experiment=NAME [overrides]
# `experiment` is not in these defaults on purpose: `+experiment=NAME` appends it last, so the
# experiment's values win over everything here. Add `+smoke=ci` for a CI-sized run.
defaults:
  - paths: default
  - hydra: default
  - energy: kia_soul_ev   # vehicle energy model parameters (Ene-D)
  - device: rtx3090       # compute device for perception energy (Ene-P)
  - knobs: paper          # perception knob space
  - accuracy: paper       # accuracy requirements A1..A8
  - world: highway        # the SUMO traffic world
  - perception: default   # the detector zoo: published figures and fitted emulators
  - levels: default       # difficulty levels: labeller, k, draws; levels.json
  - _self_

task_name: train     # names the output folder; every experiment sets its own
task: null           # the experiment's Python module, set by experiment/NAME.yaml
seed: 0              # drives every random generator of the run
smoke: false         # set by +smoke=ci
sweep_metrics: []    # metrics.json keys (dotted) returned to a Hydra sweeper
