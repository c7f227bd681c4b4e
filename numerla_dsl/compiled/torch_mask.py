"""Torch action masks: `Ruleset.mask_logits` sets the logits of disallowed choices to -inf.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from numerla_dsl import ir as I
from numerla_dsl.compiled.batch import BatchDecision
from numerla_dsl.decision import Decision

if TYPE_CHECKING:  # torch is imported lazily: `import numerla_dsl` must stay cheap
    import torch


class TorchMask:
    """Action masks for torch policies (a mixin of `Ruleset`)."""

    # -- torch ---------------------------------------------------------------------------------
    def discrete_actions(self) -> list[str]:
        return [c.name for c in self.ir.controls if not isinstance(c, I.Interval)]

    def mask_logits(self, logits: "torch.Tensor", modes: Any, action: str | None = None) -> "torch.Tensor":
        """`logits` with the choices the rules disallow set to -inf.

        `logits` is (n_choices,) for one mode or (N, n_choices) for a batch; `modes` is one mode (a
        mapping or vector), an (N, n_mode_vars) array, a list of N modes, or a precomputed
        `Decision` / `BatchDecision`. `action` names the discrete control (default: the only one).
        """
        import torch

        if not isinstance(logits, torch.Tensor):
            raise ValueError(f"mask_logits needs a torch.Tensor of logits; got {type(logits).__name__}")
        if action is None:
            names = [c.name for c in self.ir.controls if not isinstance(c, I.Interval) and c.role == "action"]
            if len(names) != 1:
                raise ValueError(f"name the discrete action to mask (one of {', '.join(self.discrete_actions())})")
            action = names[0]
        self._batch()
        if action not in self._mask_tables:
            raise ValueError(f"{action!r} is not a discrete control; known: {', '.join(self._mask_tables)}")
        n_choices = self._mask_tables[action].shape[1]
        if logits.ndim not in (1, 2) or logits.shape[-1] != n_choices:
            raise ValueError(f"logits for {action!r} must be (n,) or (N, {n_choices}); got {tuple(logits.shape)}")
        if logits.ndim == 1:
            d = modes if isinstance(modes, Decision) else self.decide(modes)
            mask = d.masks[action]
        else:
            if isinstance(modes, BatchDecision):
                bd = modes
            elif isinstance(modes, np.ndarray) or (isinstance(modes, torch.Tensor)):
                arr = modes.detach().cpu().numpy() if isinstance(modes, torch.Tensor) else modes
                bd = self.decide_batch(arr)
            else:
                ds = [m if isinstance(m, Decision) else self.decide(m) for m in modes]
                mask = np.stack([d.masks[action] for d in ds]) if ds else np.zeros((0, n_choices), bool)
                bd = None
            if bd is not None:
                mask = bd.masks[action]
            if mask.shape[0] != logits.shape[0]:
                raise ValueError(f"{logits.shape[0]} rows of logits but {mask.shape[0]} modes")
        allowed = torch.tensor(np.asarray(mask, dtype=bool), device=logits.device)
        return logits.masked_fill(~allowed, float("-inf"))
