"""End-to-end EneAD: adaptive perception in the closed loop, against the paper's baselines.

- :mod:`enead.pipeline.level_source`: the difficulty classifier in the loop (renders the
  ego's cameras from the simulator, degrades them by the route's weather, MC-dropout
  prediction at a configured rate);
- :mod:`enead.pipeline.experiment`: ``+experiment=end_to_end framework=NAME``: one compared
  framework (config group ``framework``) driven over the test routes with its perception and
  its trained policy.

The report that puts the frameworks side by side is :mod:`enead.report.end_to_end`.
"""

# The compared frameworks (config group framework/), in the order the reproduction runs them
# and the report shows them: the paper's baselines, then EneAD and its Oracle.
FRAMEWORKS = ("auto", "sparse", "quantize", "distill", "ecofusion", "enead", "oracle")
