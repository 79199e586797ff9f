# @package decision.agent
# The rule-based driver (IDM car following, MOBIL lane changes) on the perceived
# observation: the warm-up driver of the learning agents, reported as a baseline.
name: rule
