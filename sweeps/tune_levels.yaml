# The paper's knob tuning: the four difficulty levels one after another (meta-surrogate on),
# 80 configurations each, then <sweep dir>/dictionary.yaml (levels x A1..A8).
#   python -m enead.sweep tune_levels [+smoke=ci] [hydra.sweeper.meta=false] [more overrides]
experiment: tune
overrides: []
