# Difficulty levels: one definition for every stage (docs/classifier.md, "Difficulty levels").
# Schema: enead.perception.levels.LevelSettings. +experiment=scenarios writes levels.json;
# the classifier, tuning, decision and end_to_end runs read it (levels.file) or, without a
# file, cut the same levels from their own scenario dataset (cached).
labeller: sparsebev     # paper: SparseBEV is the unified detector
count: 4                # paper: k = 4
draws: 8                # R emulator draws whose mean NDS scores a scenario
group_by: [condition, severity]   # a scenario's kind: what a camera sees (density adds R^2 0.004)
cut: gaps               # kinds sorted by NDS, cut at the widest NDS gaps
min_share: 0.08         # each level holds at least 8% of the training scenarios
retest: true            # R other draws: how many levels hold (levels.json "retest")
workers: 2              # processes drawing the labeller (speed only)
file: null
