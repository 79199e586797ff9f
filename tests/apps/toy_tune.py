"""A toy Hydra app for the enead_bo sweeper: a 'detector' whose cost and accuracy are known.

``fail_skip`` makes that frame skip fail (an exception), ``nan_skip`` return NaN accuracy;
``report_sem`` adds the accuracy's standard error (``nds_sem``, :func:`nds_sem`).
"""

from __future__ import annotations

import hydra
from omegaconf import DictConfig

COST = {"small": 1.0, "medium": 3.0, "large": 9.0}
QUALITY = {"small": 0.50, "medium": 0.65, "large": 0.76}


def objectives(model: str, skip: int, level: int) -> dict[str, float]:
    return {
        "flops": COST[model] / (skip + 1),
        "nds": QUALITY[model] - 0.012 * skip - 0.02 * (level - 1) * (model == "small"),
    }


def nds_sem(model: str, skip: int) -> float:
    """The standard error the toy reports for its accuracy (with ``report_sem``)."""
    return 0.001 * (skip + 1) + 0.01 * (model == "large")


def cost_estimate(params: dict, config) -> float:
    return COST[params["model"]] / (params["skip"] + 1)


@hydra.main(version_base="1.3", config_path="conf", config_name="toy")
def main(cfg: DictConfig) -> dict[str, float]:
    if cfg.skip == cfg.fail_skip:
        raise RuntimeError(f"skip {cfg.skip} crashes this toy")
    values = objectives(cfg.model, cfg.skip, cfg.level)
    if cfg.skip == cfg.nan_skip:
        values["nds"] = float("nan")
    if cfg.report_sem:
        values["nds_sem"] = nds_sem(cfg.model, cfg.skip)
    return values


if __name__ == "__main__":
    main()
