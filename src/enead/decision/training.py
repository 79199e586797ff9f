"""Training a decision agent with Lightning, on any environment: the budget's settings
(``decision.training``), the agent's LightningModule for an env's spaces, and the fit that
resumes from a run's last checkpoint. The driving experiment (enead.decision.experiment) and
the gymnasium one (enead.decision.gym_experiment) both train through here.
"""

from __future__ import annotations

import logging
import time
from dataclasses import asdict, dataclass
from typing import Any

from enead.config.schemas import spec
from enead.decision.agents import AgentSettings
from enead.decision.agents.shield import check_names
from enead.utils.run import RunContext, run_loggers

log = logging.getLogger(__name__)


@dataclass
class TrainingSettings:
    total_frames: int = spec(150_000, help="environment steps of training", min=0)
    frames_per_batch: int = spec(100, help="steps collected per training step", min=1)
    updates_per_frame: float = spec(0.5, help="gradient updates per collected step", min=0.0)
    warmup_frames: int = spec(5_000, help="first steps driven by the rule driver", min=0)
    learn_start: int = spec(1_000, help="transitions stored before the first update", min=1)
    collector_process: bool = spec(
        True, help="step the environment in its own process, beside the learner"
    )
    checkpoint_every: int = spec(
        2_000, help="optimizer steps between checkpoints (Lightning's global step)", min=1
    )
    shield: list[str] = spec(
        [],
        help="the safety shield's checks the collector acts under while training, with "
        "decision.shield's thresholds: [] (the paper's: unshielded), [lane_change], "
        "[longitudinal, lane_change]; the replay buffer stores the executed, shielded action",
    )

    def __post_init__(self) -> None:
        check_names(self.shield, "decision.training.shield")


def _frame_progress(label: str):
    """Frames of the budget with an ETA, on the terminal and in train.log (Lightning's own
    bar cannot know a collector's length: it read "Epoch 0/-2 12/-- -:--:--")."""
    from enead.utils.progress import lightning_progress

    return lightning_progress(
        label,
        "frames",
        total=lambda trainer, module: module.total_frames,
        done=lambda trainer, module: module.frames,
        bar=True,
        shown=lambda trainer: {
            name.removeprefix("train/"): float(value)
            for name, value in trainer.progress_bar_metrics.items()
            if name != "train/frames"
        },
    )


def _trainer(context: RunContext, training: TrainingSettings, label: str, callbacks: list):
    import warnings

    import pytorch_lightning as pl

    # Expected here, so not worth a page of log each run: checkpoints hold the state after
    # the step's updates (what resuming needs), and the target networks are soft-updated by
    # the module itself (agents.losses.soft_update), not by a torchrl updater.
    warnings.filterwarnings("ignore", message="Using ModelCheckpoint with manual optimization")
    warnings.filterwarnings("ignore", message="No target network updater has been associated")

    loggers = run_loggers(context)
    checkpoints = context.output_dir / "checkpoints"
    trainer = pl.Trainer(
        max_epochs=-1,  # the module stops at its frame budget
        logger=loggers,
        default_root_dir=context.output_dir,
        callbacks=[
            pl.callbacks.ModelCheckpoint(
                dirpath=checkpoints,
                every_n_train_steps=training.checkpoint_every,
                save_last=True,
                save_top_k=1,
                # a resumed run keeps writing last.ckpt (Lightning would start last-v1.ckpt
                # beside the one it resumed from, and a second resume would go back to that)
                enable_version_counter=False,
            ),
            _frame_progress(label),
            *callbacks,
        ],
        accelerator="cpu",
        devices=1,
        enable_progress_bar=False,  # _frame_progress() shows the frames with their total
        enable_model_summary=False,
        log_every_n_steps=10,
    )
    return trainer, checkpoints / "last.ckpt"


def decision_module(
    agent: AgentSettings,
    spaces: tuple[int, int, int],
    training: TrainingSettings,
    make_collector,
    rule_driver=None,
    shield=None,
):
    """The agent's LightningModule for ``spaces`` (observation size, K, P) with the training
    budget's sizes; ``rule_driver``: the env's rule policy, where it has one (the driving
    env's: :func:`rule_driver`); ``shield``: see :func:`training_shield`."""
    from enead.decision.module import DecisionModule

    t = training
    return DecisionModule(
        asdict(agent),
        *spaces,
        total_frames=t.total_frames,
        frames_per_batch=t.frames_per_batch,
        updates_per_frame=t.updates_per_frame,
        warmup_frames=t.warmup_frames,
        learn_start=t.learn_start,
        make_collector=make_collector,
        rule_driver=rule_driver,
        shield=shield,
    )


def train_module(
    module,
    context: RunContext,
    training: TrainingSettings,
    *,
    label: str = "decision training",
    callbacks: tuple = (),
) -> dict[str, Any]:
    """Train ``module`` to its frame budget with Lightning, resuming from the run
    directory's last checkpoint; the training summary for metrics.json."""
    if not (module.settings.learns and training.total_frames > 0):
        return {"frames": 0, "updates": 0, "seconds": 0.0}
    trainer, last = _trainer(context, training, label, list(callbacks))
    if last.is_file():
        module.resume_from(last)
    if module.frames < training.total_frames:
        started = time.perf_counter()
        trainer.fit(module)
        module.training_seconds += time.perf_counter() - started
        # the finished state as well: rerunning a finished run then evaluates its network
        # instead of retraining it from the last periodic checkpoint
        trainer.save_checkpoint(last)
    else:
        log.info("training finished at frame %d already: evaluating its network", module.frames)
    return {
        "frames": module.frames,
        "updates": module.updates,
        "seconds": module.training_seconds,
        "buffer": len(module.buffer),
        "collector_restarts": module.collector_restarts,
        "shield": list(training.shield),
        "shield_overrides": module.shield_overrides,
    }
