"""The optimum of the simulated Find MDP: backward induction over FindEnv's own state rows.

**The model.** A state is FindEnv's ``state`` row: the whole world (ELD's target, where every
object is, the location ELD has in mind, what HEL holds as O_T / L / shown object, the
simulator's fed-back beliefs and last move, the turn, what HEL has seen, eliminated and
shown). An action is one of HEL's P (action, DA) pairs. A transition is FindEnv's step composed
with :class:`~findrl.envs.transforms.ErrorInjection` (``p_ot``, ``p_l``) and the run's
precondition handling; the reward is the reward config. A transition is a function of the row,
the pair, the env's uniforms and the simulator's softmax, and this module enumerates every
outcome with its probability by running the env's own step functions (``_hel_move``,
``_move_codes``, ``_logits``, ``_ground_eld``) on expanded batches with forced uniforms:

* a tie-break ``argmax(pref + u)`` over integer preferences (where HEL looks, which object it
  takes out, which location ELD guesses): each index ``j`` is forced by ``u = e_j / 2``; ``j``
  is a possible outcome iff the env then picks ``j``, and the possible ones are equally likely
  (the env's uniforms are iid), so each gets ``1 / #possible``;
* a mishearing: flipped or not, and each wrong value, with the env's probabilities;
* ELD's answer: ``simulator_mode=argmax``: the one answer; ``sample``: every (beliefs, action,
  DA) whose joint probability is at least ``eps``; the mass left out is bounded (below).

States are deduplicated by their bytes in each layer (the turn is a column, so layers never
mix) and the values are computed backwards from the last turn M: exact finite-horizon
dynamic programming on this model.

**What it is exact for, what it bounds.** HEL in this MDP sees the whole state (the target,
where it is, what it misheard), so ``V*(s0)`` is an *oracle upper bound*: no HEL policy that
sees less (the paper's observation, the realistic one, with any memory, randomised or not)
has a higher expected return from ``s0``; it is the exact optimum for a HEL that sees the
world. Moves that break a precondition are left out: under the penalty they do what the
no-op does at reward ``-z`` (no better than the no-op's when ``-z <= min(step, failure)``,
checked), under the mask they are not allowed.

Each value is an interval ``[lo, hi]``: exact (``lo == hi`` up to float rounding) when nothing
was pruned; a pruned response, a layer past ``max_states`` or a turn past ``horizon`` is
given every return an episode could still have from there (``[min, max]`` over "success at
the k-th move" and "timeout"). The optimum of the start-state distribution is estimated by
sampling start states from the env's own reset (seeded) and averaging their exact values,
with a normal 95% interval over the sample.

**Tractability** (find_study, M = 20, measured on 2 loaded cores): with
``simulator_mode=argmax`` every start state is exact by horizon 6 (some 10^4-10^5 states a
layer, 1-10 minutes for 40-48 start states); with ``sample`` ELD keeps some 50 answers a
(state, pair) at eps = 1e-4 and the states grow about 6-fold a turn (1, 645, 6,662, 39,623,
205,731 from one start state; on the default dqn_warm simulator, 16 start states give
119,467 outcomes in the first turn alone, some 500 per (state, move): ELD's three fed-back
beliefs, its action and DA, the location it guesses and the mishearing multiply), so only a
short horizon's bounds are within reach.

**Sample mode: the hindsight bound.** :func:`hindsight_bound` is the reference there: the
perfect-information relaxation (an oracle that knows every random draw of the episode in
advance, the simulator's included), an upper bound of every HEL policy's expected return,
estimated by Monte Carlo with a 95% interval. On find_study (error 0.25, the default
simulator) every one of 1,024 episodes is settled by depth 6 in some 30 s on 2 loaded cores
(256 episodes, results.md's, in a few seconds): E[Z] = -0.19 [-0.25, -0.14]; kitchen 0.10
[0.03, 0.17] by depth 8 (``bench/optimum.py --mode sample``). How loose it is can be seen
where the DP is exact: with ``simulator_mode=argmax`` on the same 48 find_study start states,
V* = -0.49 [-0.66, -0.32] (1,400 s) and E[Z] = -0.48 [-0.75, -0.21], a paired gap of
+0.01 ± 0.19: knowing the draws in advance is worth little there.

Example::

    sol = solve(env, start_states(env, 256, seed=0))
    sol.mean_value(), sol.ci95()
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field, replace

import torch
from tensordict import TensorDict
from torchrl.envs import ActionMask, EnvBase

from findrl.envs.find_env import MISHEAR, Col, FindEnv
from findrl.envs.transforms import ErrorInjection, PreconditionPenalty
from findrl.modules.features import BELIEF_HEADS
from findrl.task import EldAction, HelAction

log = logging.getLogger(__name__)

__all__ = [
    "HindsightBound",
    "OptimumConfig",
    "OptimumEstimate",
    "OptimumSolution",
    "hindsight_bound",
    "optimal_value",
    "solve",
    "start_states",
]


@dataclass
class OptimumConfig:
    """How far the solver enumerates (see the module docstring)."""

    #: ELD's answers (sample mode) of joint probability below this are pruned and bounded.
    eps: float = 1e-4
    #: A layer with more states is not expanded (its states get the bounds).
    max_states: int = 3_000_000
    #: Expand at most this many turns (None: the env's M); later turns get the bounds.
    horizon: int | None = None
    #: (state, pair) rows expanded at once (memory: some kB a row in sample mode).
    chunk: int = 2048
    #: Merge states that differ only in columns no step reads (:data:`UNREAD_COLS`).
    lump: bool = True

    def __post_init__(self) -> None:
        if not 0.0 <= self.eps < 1.0:
            raise ValueError(f"optimum.eps = {self.eps!r}: expected a probability in [0, 1)")
        for name in ("max_states", "chunk"):
            if getattr(self, name) < 1:
                raise ValueError(f"optimum.{name} = {getattr(self, name)!r}: expected >= 1")
        if self.horizon is not None and self.horizon < 1:
            raise ValueError(f"optimum.horizon = {self.horizon!r}: expected >= 1 or None")


#: Columns of the state that FindEnv's step writes but never reads (what HEL's realistic
#: observation shows, what was first heard this move, HEL's last action): states that differ
#: only there have the same futures, so the solver may merge them (``OptimumConfig.lump``;
#: ``tests/test_optimum.py`` checks that a step's outcomes do not depend on them).
UNREAD_COLS = (Col.REV_OT, Col.REV_L, Col.REV_O, Col.OT_HEARD, Col.L_HEARD, Col.LAST_HEL)


def lumped(state: torch.Tensor) -> torch.Tensor:
    """``state`` with :data:`UNREAD_COLS` zeroed (a copy)."""
    out = state.clone()
    out[:, list(UNREAD_COLS)] = 0
    return out


@dataclass
class _Layer:
    states: torch.Tensor  # (N, K) distinct state rows at this turn
    x_state: torch.Tensor  # (X,) the state of each expanded (state, pair) row
    x_pair: torch.Tensor  # (X,) its pair
    x_pruned: torch.Tensor  # (X,) probability mass left out (pruned answers)
    o_x: torch.Tensor  # (O,) outcome -> its (state, pair) row
    o_p: torch.Tensor  # (O,) probability
    o_r: torch.Tensor  # (O,) reward
    o_next: torch.Tensor  # (O,) next state in the next layer, -1 when the episode ends
    v_lo: torch.Tensor = field(default_factory=lambda: torch.zeros(0))
    v_hi: torch.Tensor = field(default_factory=lambda: torch.zeros(0))
    best: torch.Tensor = field(default_factory=lambda: torch.zeros(0, dtype=torch.long))


@dataclass
class OptimumSolution:
    """The solved layers; ``start`` maps each sampled start state to a row of layer 0."""

    layers: list[_Layer]
    start: torch.Tensor
    lump: bool
    #: States per layer (the last one the frontier when the enumeration stopped early).
    state_counts: list[int]
    #: Whether some states or answers were cut (a frontier or pruned answers).
    cut: bool
    seconds: float
    #: the turn of the start states (layer i holds the states at turn turn0 + i)
    turn0: int = 0

    def start_values(self) -> tuple[torch.Tensor, torch.Tensor]:
        """``V*`` bounds (lo, hi) of each sampled start state."""
        layer = self.layers[0]
        return layer.v_lo[self.start], layer.v_hi[self.start]

    @property
    def exact(self) -> bool:
        """Whether every start state's value is exact: its bounds meet (a cut that cannot
        change the optimum leaves them equal)."""
        lo, hi = self.start_values()
        return bool(((hi - lo) <= 1e-4).all())

    def mean_value(self) -> tuple[float, float]:
        """The mean over the sampled start states of the lower and upper bound of ``V*``."""
        lo, hi = self.start_values()
        return lo.mean().item(), hi.mean().item()

    def ci95(self) -> tuple[float, float]:
        """A normal 95% interval of the start distribution's optimum: from the lower bounds'
        mean minus 1.96 standard errors to the upper bounds' mean plus 1.96."""
        lo, hi = self.start_values()
        n = lo.numel()
        se = max(lo.std().item(), hi.std().item()) / math.sqrt(n) if n > 1 else 0.0
        return lo.mean().item() - 1.96 * se, hi.mean().item() + 1.96 * se

    def best_pair(self, state: torch.Tensor) -> torch.Tensor:
        """The optimal pair (by the lower bound) of each row of ``state``; -1 where the state
        is not in the solution (not reached by the enumeration, or past its frontier)."""
        out = torch.full((state.shape[0],), -1, dtype=torch.long)
        state = lumped(state) if self.lump else state
        turn = state[:, Col.TURN].long()
        for t, layer in enumerate(self.layers):
            rows = (turn == self.turn0 + t).nonzero().squeeze(1)
            if not rows.numel() or not layer.best.numel():
                continue
            idx = _lookup(layer.states, state.index_select(0, rows))
            found = idx >= 0
            out[rows[found]] = layer.best[idx[found]]
        return out


# -- the env's uniforms, forced --------------------------------------------------------------
class _ForcedDraws:
    """Stands in for ``FindEnv._rand`` while the solver steps: each draw returns the pattern
    the enumeration asks for (see the module docstring). A draw where the enumeration expects
    none raises, so a change of the env's random draws cannot pass unnoticed."""

    def __init__(self, env: FindEnv) -> None:
        self.env = env
        self.where: str | None = None
        self.loc: int | None = None  # HEL's look (verify_l / verify_o without a location)
        self.obj: int | None = None  # the object verify_o takes out
        self.guess: int | None = None  # the location ELD names without one in mind
        self.mishear: torch.Tensor | None = None  # the 4 uniforms of ErrorInjection

    def rand(self, *shape: int) -> torch.Tensor:
        if len(shape) != 2:
            raise RuntimeError(f"optimum: unexpected draw of shape {shape} in FindEnv")
        n, w = shape
        if n == 0:
            return torch.zeros(n, w)
        if self.where == "mishear":
            if self.mishear is None:
                raise RuntimeError("optimum: FindEnv misheard where the enumeration did not")
            return self.mishear.expand(n, w).clone()
        j = {"loc": self.loc, "obj": self.obj, "guess": self.guess}.get(self.where or "")
        if j is None:
            raise RuntimeError(f"optimum: FindEnv drew ({self.where}) where none was expected")
        u = torch.zeros(n, w)
        u[:, j] = 0.5
        return u

    def _wrap(self, name: str, where: str):
        orig = getattr(self.env, name)

        def wrapped(*args, **kwargs):
            before, self.where = self.where, where
            try:
                return orig(*args, **kwargs)
            finally:
                self.where = before

        return wrapped

    @contextmanager
    def patched(self) -> Iterator[_ForcedDraws]:
        names = {"_look": "loc", "_take_out": "obj", "_ground_eld": "guess", "_mishear": "mishear"}
        taken = [n for n in ("_rand", *names) if n in vars(self.env)]
        if taken:
            raise RuntimeError(f"optimum: FindEnv instance already overrides {taken}")
        wrapped = {n: self._wrap(n, w) for n, w in names.items()}
        try:
            self.env._rand = self.rand  # type: ignore[method-assign]
            for n, f in wrapped.items():
                setattr(self.env, n, f)
            yield self
        finally:
            for n in ("_rand", *names):
                vars(self.env).pop(n, None)


# -- the pieces of the run's env ----------------------------------------------------------------
@dataclass(frozen=True)
class _Model:
    base: FindEnv
    p_ot: float
    p_l: float
    #: whether a pair's precondition is enforced (penalty / mask): such moves are left out
    preconditions: bool


def _model(env: EnvBase) -> _Model:
    base = getattr(env, "base_env", env)
    if not isinstance(base, FindEnv):
        raise TypeError(f"optimum needs a FindEnv (or a TransformedEnv of one), got {env}")
    p_ot = p_l = 0.0
    preconditions = False
    transforms = list(getattr(env, "transform", []) or [])
    for t in transforms:
        if isinstance(t, ErrorInjection):
            p_ot, p_l = t.p_ot, t.p_l
        elif isinstance(t, PreconditionPenalty):
            r = base.reward_cfg
            if -t.z > min(r.step, r.failure):
                raise ValueError(
                    f"preconditions.z = {t.z!r}: the optimum leaves out precondition-breaking "
                    f"moves, which is exact only for -z <= min(reward.step, reward.failure) = "
                    f"{min(r.step, r.failure)}"
                )
            preconditions = True
        elif isinstance(t, ActionMask):
            preconditions = True
        else:
            raise TypeError(f"optimum: unknown transform {type(t).__name__} of the env")
    return _Model(base, p_ot, p_l, preconditions)


def start_states(env: EnvBase, n: int, seed: int) -> torch.Tensor:
    """``n`` start states from the env's own reset (seeded as :func:`evaluate_policy`
    seeds it: ``env.set_seed(seed)``, then resets), ``(n, K)``."""
    if n < 1:
        raise ValueError(f"n = {n!r}: expected at least 1 start state")
    env.set_seed(seed)
    rows = []
    while sum(r.shape[0] for r in rows) < n:
        rows.append(env.reset().get("state"))
    return torch.cat(rows)[:n].clone()


def _return_bounds(base: FindEnv, k: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The least and most return an episode can still collect with ``k`` >= 1 moves left:
    success at the i-th move ((i-1)·step + success) or a timeout ((k-1)·step + failure)."""
    r = base.reward_cfg
    k = k.float()
    success_first, success_last = r.success, (k - 1) * r.step + r.success
    timeout = (k - 1) * r.step + r.failure
    lo = torch.minimum(torch.minimum(success_last, timeout), torch.full_like(k, success_first))
    hi = torch.maximum(torch.maximum(success_last, timeout), torch.full_like(k, success_first))
    return lo, hi


def _lookup(table: torch.Tensor, rows: torch.Tensor) -> torch.Tensor:
    """The index of each of ``rows`` in the distinct rows ``table`` (-1: absent)."""
    both, inv = torch.unique(torch.cat([table, rows]), dim=0, return_inverse=True)
    where = torch.full((both.shape[0],), -1, dtype=torch.long)
    where[inv[: table.shape[0]]] = torch.arange(table.shape[0])
    return where[inv[table.shape[0] :]]


# -- one step, every outcome ---------------------------------------------------------------------
class _Expander:
    """Every outcome of (state, pair) rows, with its probability (see the module docstring)."""

    def __init__(self, model: _Model, cfg: OptimumConfig) -> None:
        self.m, self.cfg = model, cfg
        self.env = model.base
        self.draws = _ForcedDraws(self.env)
        self.mishear_patterns = self._mishear_patterns()

    def _mishear_patterns(self) -> list[tuple[torch.Tensor, float]]:
        """ErrorInjection's outcomes as forced uniforms (u_ot, u_l, u_wrong_ot, u_wrong_l)."""
        env, m = self.env, self.m
        if m.p_ot == 0.0 and m.p_l == 0.0:
            return []

        def outcomes(p: float, n: int) -> list[tuple[float, float, float]]:
            out = [(p, 0.5, 1.0 - p)] if p < 1.0 else []  # u = p: not flipped (u < p)
            if n > 1 and p > 0.0:
                out += [(0.0, (w + 0.5) / (n - 1), p / (n - 1)) for w in range(n - 1)]
            if n <= 1:
                out = [(1.0, 0.5, 1.0)]  # the env never flips a slot of one value
            return out

        pats = []
        for u0, u2, w_ot in outcomes(m.p_ot, env.n_obj):
            for u1, u3, w_l in outcomes(m.p_l, env.n_loc):
                pats.append((torch.tensor([u0, u1, u2, u3]), w_ot * w_l))
        return pats

    @torch.no_grad()
    def expand(self, states: torch.Tensor, pairs: torch.Tensor) -> dict[str, torch.Tensor]:
        with self.draws.patched():
            hel = self._hel_moves(states, pairs)
            eld = self._eld_answers(hel)
            return self._ground(hel, eld, pairs.numel())

    # stage 1: HEL's move (where it looks, what it takes out)
    def _hel_moves(self, states: torch.Tensor, pairs: torch.Tensor) -> dict[str, torch.Tensor]:
        env, d = self.env, self.draws
        act = env._pair_action.index_select(0, pairs)
        n_loc, n_obj = env.n_loc, env.n_obj
        parts: list[dict[str, torch.Tensor]] = []
        is_vl, is_vo = act == HelAction.verify_l, act == HelAction.verify_o
        for kind, mask in (("plain", ~(is_vl | is_vo)), ("vl", is_vl), ("vo", is_vo)):
            rows = mask.nonzero().squeeze(1)
            if not rows.numel():
                continue
            js = [(None, None)]
            if kind == "vl":
                js = [(j, None) for j in range(n_loc)]
            elif kind == "vo":
                js = [(j, k) for j in range(n_loc) for k in range(n_obj)]
            runs = []
            for j, k in js:
                d.loc, d.obj = j, k
                st = states.index_select(0, rows).contiguous()
                facts = env._hel_move(st, pairs.index_select(0, rows), act.index_select(0, rows))
                runs.append((st, facts))
            d.loc = d.obj = None
            n = rows.numel()
            if kind == "plain":
                w = torch.ones(n, 1)
            else:
                loc = torch.stack([st[:, Col.HEL_LOC].long() for st, _ in runs], 1)
                j_of = torch.tensor([j for j, _ in js])
                valid = loc == j_of
                if kind == "vo":
                    shown = torch.stack([st[:, Col.HEL_SHOWN].long() for st, _ in runs], 1)
                    k_of = torch.tensor([k for _, k in js])
                    valid &= (shown == k_of) | ((shown < 0) & (k_of == 0))
                    per_loc = valid.view(n, n_loc, n_obj).sum(2, keepdim=True)
                    n_locs = (per_loc > 0).sum(1, keepdim=True)
                    w = (valid.view(n, n_loc, n_obj) / (per_loc * n_locs).clamp_min(1)).view(n, -1)
                else:
                    w = valid / valid.sum(1, keepdim=True).clamp_min(1)
                if not bool((w.sum(1) - 1).abs().max() < 1e-5):
                    raise RuntimeError("optimum: a HEL look with no possible outcome")
            for i, (st, facts) in enumerate(runs):
                keep = (w[:, i] > 0).nonzero().squeeze(1)
                parts.append(
                    {
                        "x": rows.index_select(0, keep),
                        "w": w[:, i].index_select(0, keep),
                        "state": st.index_select(0, keep),
                        "act": act.index_select(0, rows).index_select(0, keep),
                        "facts": [f.index_select(0, keep) for f in facts],
                    }
                )
        out = {k: torch.cat([p[k] for p in parts]) for k in parts[0] if k != "facts"}
        out["facts"] = [torch.cat(f) for f in zip(*(p["facts"] for p in parts), strict=True)]
        return out

    # stage 2: ELD's answers and their probabilities
    def _eld_answers(self, hel: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        env = self.env
        codes = torch.stack(env._move_codes(*hel["facts"]), -1)
        heads = env.simulator.split(env._logits(codes))
        mask = env._eld_das  # (n_act, n_da)
        da_logits = heads["da"].unsqueeze(1).masked_fill(~mask, -torch.inf)
        if env.cfg.simulator_mode == "argmax":
            action = heads["action"].argmax(-1)
            da = (
                da_logits.gather(1, action.view(-1, 1, 1).expand(-1, 1, mask.shape[1]))
                .squeeze(1)
                .argmax(-1)
            )
            beliefs = torch.stack([heads[h].argmax(-1) for h in BELIEF_HEADS], 1)
            n = action.shape[0]
            return {
                "h": torch.arange(n),
                "p": torch.ones(n),
                "action": action,
                "da": da,
                "beliefs": beliefs,
                "pruned": torch.zeros(n),
            }
        pb = [heads[h].softmax(-1) for h in BELIEF_HEADS]
        pa = heads["action"].softmax(-1)
        pd = da_logits.softmax(-1).nan_to_num(0.0)  # an action with no DA: no mass
        joint = pb[0][:, :, None, None] * pb[1][:, None, :, None] * pb[2][:, None, None, :]
        joint = joint.flatten(1)[:, :, None, None] * (pa.unsqueeze(-1) * pd)[:, None]
        keep = joint >= max(self.cfg.eps, 1e-30)
        pruned = (1.0 - (joint * keep).sum((1, 2, 3))).clamp_min(0.0)
        h, b, a, dd = keep.nonzero(as_tuple=True)
        bs = pb[0].shape[1]
        beliefs = torch.stack([b // (bs * bs), b // bs % bs, b % bs], 1)
        return {
            "h": h,
            "p": joint[h, b, a, dd],
            "action": a,
            "da": dd,
            "beliefs": beliefs,
            "pruned": pruned,
        }

    # stage 3: ELD's answer in the world (its guess, what HEL hears), reward and end
    def _ground(self, hel: dict, eld: dict[str, torch.Tensor], n_x: int) -> dict[str, torch.Tensor]:
        env = self.env
        h = eld["h"]
        state = hel["state"].index_select(0, h)
        act = hel["act"].index_select(0, h)
        action, da, beliefs = eld["action"], eld["da"], eld["beliefs"]
        p = hel["w"].index_select(0, h) * eld["p"]
        c = state[:, : len(Col)]
        success = (
            (act == HelAction.verify_o)
            & (c[:, Col.HEL_SHOWN] == c[:, Col.TARGET])
            & (action == EldAction.affirm)
        )
        gives_l = env._gives_l.index_select(0, action)
        heard = (env._gives_ot.index_select(0, action) & (c[:, Col.OT_GIVEN] == 0)) | (
            gives_l & (c[:, Col.L_GIVEN] == 0)
        )
        heard &= bool(self.mishear_patterns)
        out: list[dict[str, torch.Tensor]] = []
        for gl in (False, True):
            for hd in (False, True):
                rows = ((gives_l == gl) & (heard == hd)).nonzero().squeeze(1)
                if rows.numel():
                    out += self._ground_group(rows, state, act, action, da, beliefs, gl, hd)
        res = {k: torch.cat([o[k] for o in out]) for k in out[0]}
        idx, w = res.pop("row"), res.pop("w")
        nxt = res.pop("state")
        turn = nxt[:, Col.TURN] + 1
        nxt[:, Col.TURN] = turn
        succ = success.index_select(0, idx)
        trunc = (turn >= env.cfg.max_turns) & ~succ
        r = env.reward_cfg
        reward = torch.where(
            succ, float(r.success), torch.where(trunc, float(r.failure), float(r.step))
        )
        x = hel["x"].index_select(0, h).index_select(0, idx)
        pruned = torch.zeros(n_x).index_add_(0, hel["x"], hel["w"] * eld["pruned"])
        return {
            "x": x,
            "p": p.index_select(0, idx) * w,
            "reward": reward,
            "done": succ | trunc,
            "state": nxt,
            "pruned": pruned,
        }

    def _ground_group(self, rows, state, act, action, da, beliefs, gl: bool, hd: bool):
        env, d, m = self.env, self.draws, self.m
        guesses = list(range(env.n_loc)) if gl else [None]
        mishears = self.mishear_patterns if hd else [(None, 1.0)]
        n = rows.numel()
        request = None
        if m.p_ot or m.p_l:
            p = torch.tensor([m.p_ot, m.p_l]).expand(n, 2)
            request = TensorDict({MISHEAR: p}, batch_size=[n])
        runs = []
        for g in guesses:
            for u, wm in mishears:
                d.guess, d.mishear = g, u
                st = state.index_select(0, rows).contiguous()
                env._ground_eld(
                    st,
                    action.index_select(0, rows),
                    da.index_select(0, rows),
                    list(beliefs.index_select(0, rows).T),
                    act.index_select(0, rows),
                    request,
                )
                runs.append((g, wm, st))
        d.guess = d.mishear = None
        if gl:
            valid = torch.stack(
                [st[:, Col.INTENDED].long() == g for g, _, st in runs[:: len(mishears)]], 1
            )
            n_valid = valid.sum(1)
            if bool((n_valid == 0).any()):
                raise RuntimeError("optimum: an ELD guess with no possible outcome")
        out = []
        for i, (_g, wm, st) in enumerate(runs):
            w = torch.full((n,), wm)
            if gl:
                w = w * valid[:, i // len(mishears)] / n_valid
            keep = (w > 0).nonzero().squeeze(1)
            out.append(
                {
                    "row": rows.index_select(0, keep),
                    "w": w.index_select(0, keep),
                    "state": st.index_select(0, keep),
                }
            )
        return out


# -- the solver ------------------------------------------------------------------------------------
@torch.no_grad()
def solve(env: EnvBase, starts: torch.Tensor, cfg: OptimumConfig | None = None) -> OptimumSolution:
    """Backward induction from the start states ``starts`` (rows of the env's ``state``) over
    every state reachable under every allowed pair (see the module docstring)."""
    cfg = cfg or OptimumConfig()
    model = _model(env)
    base = model.base
    M = base.cfg.max_turns
    horizon = M if cfg.horizon is None else min(cfg.horizon, M)
    ex = _Expander(model, cfg)
    t0 = time.perf_counter()
    canon = lumped if cfg.lump else (lambda s: s)
    states, start = torch.unique(canon(starts), dim=0, return_inverse=True)
    if bool((states[:, Col.TURN] != states[0, Col.TURN]).any()):
        raise ValueError("optimum: the start states must all be at the same turn")
    turn0 = int(states[0, Col.TURN])
    layers: list[_Layer] = []
    counts: list[int] = []
    cut = False
    P = base.n_pairs
    for t in range(turn0, M):
        counts.append(states.shape[0])
        if t - turn0 >= horizon or states.shape[0] > cfg.max_states:
            cut = True
            log.info("optimum: turn %d with %d states is the frontier", t, states.shape[0])
            break
        if model.preconditions:
            allowed = base.observe(states)["action_mask"]
        else:
            allowed = torch.ones(states.shape[0], P, dtype=torch.bool)
        x_state, x_pair = allowed.nonzero(as_tuple=True)
        o_x, o_p, o_r, o_next_rows, o_done = [], [], [], [], []
        pruned = torch.zeros(x_state.numel())
        nexts: list[torch.Tensor] = []
        for lo in range(0, x_state.numel(), cfg.chunk):
            xs = torch.arange(lo, min(lo + cfg.chunk, x_state.numel()))
            res = ex.expand(states.index_select(0, x_state[xs]), x_pair[xs])
            pruned[xs] += res["pruned"]
            live = ~res["done"]
            uniq, inv = torch.unique(canon(res["state"][live]), dim=0, return_inverse=True)
            nxt = torch.full((res["x"].numel(),), -1, dtype=torch.long)
            nxt[live] = inv + sum(u.shape[0] for u in nexts)
            nexts.append(uniq)
            o_x.append(xs[res["x"]])
            o_p.append(res["p"])
            o_r.append(res["reward"])
            o_next_rows.append(nxt)
            o_done.append(res["done"])
        allnext = torch.cat(nexts) if nexts else states[:0]
        nxt_states, remap = torch.unique(allnext, dim=0, return_inverse=True)
        o_next = torch.cat(o_next_rows)
        if remap.numel():
            o_next = torch.where(o_next >= 0, remap[o_next.clamp_min(0)], -1)
        layers.append(
            _Layer(
                states,
                x_state,
                x_pair,
                pruned,
                torch.cat(o_x),
                torch.cat(o_p),
                torch.cat(o_r),
                o_next,
            )
        )
        if pruned.numel() and pruned.max().item() > 0:
            cut = True
        log.info(
            "optimum: turn %d: %d states, %d moves, %d outcomes (%.1f s)",
            t,
            states.shape[0],
            x_state.numel(),
            o_next.numel(),
            time.perf_counter() - t0,
        )
        states = nxt_states
        if not states.shape[0]:
            break
    # the frontier's bounds, then backwards
    k_front = torch.full((states.shape[0],), M - turn0 - len(layers))
    if states.shape[0] and int(k_front[0]) > 0:
        v_lo, v_hi = _return_bounds(base, k_front)
    else:
        v_lo = v_hi = torch.zeros(states.shape[0])
    for i in range(len(layers) - 1, -1, -1):
        layer = layers[i]
        k = torch.full((1,), M - turn0 - i)
        b_lo, b_hi = _return_bounds(base, k)
        cont = layer.o_next >= 0
        nx = layer.o_next.clamp_min(0)
        n_x = layer.x_state.numel()
        q = []
        for v_next, bound in ((v_lo, b_lo), (v_hi, b_hi)):
            val = layer.o_r + torch.where(cont, v_next[nx] if v_next.numel() else 0.0, 0.0)
            qx = torch.zeros(n_x).index_add_(0, layer.o_x, layer.o_p * val)
            q.append(qx + layer.x_pruned * bound)
        n = layer.states.shape[0]
        layer.v_lo = torch.full((n,), -torch.inf).scatter_reduce_(0, layer.x_state, q[0], "amax")
        layer.v_hi = torch.full((n,), -torch.inf).scatter_reduce_(0, layer.x_state, q[1], "amax")
        # the best pair by the lower bound: the first (state, pair) row reaching the max
        is_best = q[0] >= layer.v_lo[layer.x_state] - 1e-6
        first = torch.full((n,), n_x, dtype=torch.long).scatter_reduce_(
            0, layer.x_state[is_best], torch.arange(n_x)[is_best], "amin"
        )
        layer.best = layer.x_pair[first]
        v_lo, v_hi = layer.v_lo, layer.v_hi
    seconds = time.perf_counter() - t0
    return OptimumSolution(layers, start, cfg.lump, counts, cut, seconds, turn0)


@dataclass(frozen=True)
class OptimumEstimate:
    """``V*`` bounds of sampled start states, and the optimum of their distribution."""

    lo: torch.Tensor
    hi: torch.Tensor
    #: the horizon that settled each start state (the last one tried where none did)
    horizon: torch.Tensor
    #: states per layer of each solve, by horizon
    state_counts: dict[int, list[int]]
    seconds: float

    @property
    def exact(self) -> bool:
        return bool(((self.hi - self.lo) <= 1e-4).all())

    def mean(self) -> tuple[float, float]:
        return self.lo.mean().item(), self.hi.mean().item()

    def ci95(self) -> tuple[float, float]:
        """Normal 95% interval: lower bounds' mean - 1.96 SE to upper bounds' mean + 1.96 SE."""
        n = self.lo.numel()
        se = max(self.lo.std().item(), self.hi.std().item()) / math.sqrt(n) if n > 1 else 0.0
        return self.lo.mean().item() - 1.96 * se, self.hi.mean().item() + 1.96 * se


def optimal_value(
    env: EnvBase,
    n_starts: int,
    seed: int,
    cfg: OptimumConfig | None = None,
    horizons: tuple[int, ...] = (4, 6, 8, 10),
) -> OptimumEstimate:
    """``V*`` of ``n_starts`` start states of the env's reset seeded with ``seed`` (the
    start-state distribution :func:`~findrl.evaluation.evaluate_policy` sees), by
    :func:`solve` with growing horizons: the start states whose bounds have not met are solved
    again with the next horizon (the optimum is usually settled turns before M)."""
    cfg = cfg or OptimumConfig()
    starts = start_states(env, n_starts, seed)
    M = getattr(env, "base_env", env).cfg.max_turns
    todo = torch.arange(n_starts)
    lo, hi = torch.zeros(n_starts), torch.zeros(n_starts)
    used = torch.zeros(n_starts, dtype=torch.long)
    counts: dict[int, list[int]] = {}
    t0 = time.perf_counter()
    hs = sorted({min(h, M) for h in horizons})
    for h in hs:
        sol = solve(env, starts.index_select(0, todo), replace(cfg, horizon=h))
        counts[h] = sol.state_counts
        l, u = sol.start_values()
        lo[todo], hi[todo], used[todo] = l, u, h
        todo = todo[(u - l) > 1e-4]
        log.info("optimum: horizon %d: %d start states not settled", h, todo.numel())
        if not todo.numel():
            break
    return OptimumEstimate(lo, hi, used, counts, time.perf_counter() - t0)


# -- sample mode: the perfect-information (hindsight) bound ------------------------------------
class _CommonDraws:
    """Stands in for ``FindEnv._rand`` while :func:`hindsight_bound` steps: every uniform a
    step draws for a row is taken from ``table[episode, turn, slot]`` of the row's episode and
    turn, so that every node of one episode at one turn sees the same uniforms (common random
    numbers), whatever HEL does there. A draw the table has no slot for raises."""

    def __init__(self, env: FindEnv, table: torch.Tensor) -> None:
        from findrl.modules.features import BELIEF_HEADS as heads

        self.env, self.table = env, table
        n_sim = len(heads) + 2 if env.cfg.simulator_mode == "sample" else 0
        widths = {"loc": env.n_loc, "obj": env.n_obj, "sim": n_sim, "guess": env.n_loc}
        widths["mishear"] = 4
        # a user model's coins (findrl.envs.persona_user: its draws of one answer, in order)
        self.user_widths = (6, env.n_obj, env.n_loc) if env.user is not None else ()
        widths["user"] = sum(self.user_widths)
        self.slot: dict[str, tuple[int, int]] = {}
        at = 0
        for name, w in widths.items():
            self.slot[name] = (at, w)
            at += w
        self.width = at
        self.ep = self.turn = torch.zeros(0, dtype=torch.long)
        self.where: str | None = None
        self.rows: torch.Tensor | None = None
        self.user_calls = 0

    def uniforms(self, rows: torch.Tensor, name: str) -> torch.Tensor:
        at, w = self.slot[name]
        u = self.table[self.ep.index_select(0, rows), self.turn.index_select(0, rows)]
        return u[:, at : at + w]

    def rand(self, *shape: int) -> torch.Tensor:
        if len(shape) != 2:
            raise RuntimeError(f"optimum: unexpected draw of shape {shape} in FindEnv")
        if self.where == "sim":  # (heads, rows): every row of the step, in order
            all_rows = torch.arange(self.ep.numel())
            if shape != (self.slot["sim"][1], all_rows.numel()):
                raise RuntimeError(f"optimum: unexpected simulator draw of shape {shape}")
            return self.uniforms(all_rows, "sim").T.contiguous()
        if self.where == "user":  # the k-th draw of the user's answer, every row
            k = self.user_calls
            self.user_calls += 1
            if k >= len(self.user_widths) or shape != (self.ep.numel(), self.user_widths[k]):
                raise RuntimeError(f"optimum: unexpected user model draw {k} of shape {shape}")
            at = sum(self.user_widths[:k])
            u = self.uniforms(torch.arange(self.ep.numel()), "user")
            return u[:, at : at + self.user_widths[k]].contiguous()
        rows = self.rows
        if self.where not in ("loc", "obj", "guess", "mishear") or rows is None:
            raise RuntimeError(f"optimum: FindEnv drew ({self.where}) where none was expected")
        if shape != (rows.numel(), self.slot[self.where][1]):
            raise RuntimeError(f"optimum: draw {self.where} of shape {shape}, expected rows {rows}")
        return self.uniforms(rows, self.where)

    @contextmanager
    def patched(self) -> Iterator[_CommonDraws]:
        env, names = self.env, ("_rand", "_look", "_take_out", "_draw_all", "_ground_eld")
        names += ("_mishear",)
        taken = [n for n in names if n in vars(env)]
        if taken:
            raise RuntimeError(f"optimum: FindEnv instance already overrides {taken}")
        look, take_out, draw_all = env._look, env._take_out, env._draw_all
        ground, mishear = env._ground_eld, env._mishear

        def in_ctx(where: str, rows: torch.Tensor | None, f, *a, **k):
            before = self.where, self.rows
            self.where, self.rows = where, rows
            try:
                return f(*a, **k)
            finally:
                self.where, self.rows = before

        def _look(state, rows, is_vo):
            self.look_rows = rows
            self.vo_rows = rows.index_select(0, is_vo.nonzero().squeeze(1))
            return in_ctx("loc", rows, look, state, rows, is_vo)

        def _take_out(sub, loc):
            return in_ctx("obj", self.vo_rows, take_out, sub, loc)

        def _draw_all(table, idx):
            return in_ctx("sim", None, draw_all, table, idx)

        def _ground_eld(state, action, *a, **k):
            # the rows whose named location is a guess, as FindEnv._ground_eld finds them
            c = state[:, : len(Col)]
            intended = c[:, Col.INTENDED].long()
            stale = (intended < 0) | (env._cells(state, env._elim_at, intended.clamp_min(0)) != 0)
            rows = (env._gives_l.index_select(0, action) & stale).nonzero().squeeze(1)
            return in_ctx("guess", rows, ground, state, action, *a, **k)

        def _mishear(heard_ot, heard_l, *a, **k):
            rows = (heard_ot | heard_l).nonzero().squeeze(1)
            return in_ctx("mishear", rows, mishear, heard_ot, heard_l, *a, **k)

        user = env.user
        if user is not None and "respond" in vars(user):
            raise RuntimeError("optimum: the user model already overrides respond")

        def respond(*a, **k):
            self.user_calls = 0
            return in_ctx("user", None, type(user).respond, user, *a, **k)

        try:
            env._rand = self.rand  # type: ignore[method-assign]
            env._look, env._take_out, env._draw_all = _look, _take_out, _draw_all
            env._ground_eld, env._mishear = _ground_eld, _mishear
            if user is not None:
                user.respond = respond
            yield self
        finally:
            for n in names:
                vars(env).pop(n, None)
            if user is not None:
                vars(user).pop("respond", None)


@dataclass(frozen=True)
class HindsightBound:
    """:func:`hindsight_bound`'s result: each sampled episode's hindsight value ``Z``."""

    z: torch.Tensor
    #: the depth of each episode's first success (0: none found within ``depth``)
    first_success: torch.Tensor
    #: episodes the search left open at ``depth`` (their ``Z`` is the best return still
    #: possible: success at the next move)
    open_: torch.Tensor
    depth: int
    nodes: list[int]
    seconds: float

    def mean(self) -> float:
        return self.z.mean().item()

    def ci95(self) -> tuple[float, float]:
        """Normal 95% interval of ``E[Z]`` over the sampled episodes (iid)."""
        n = self.z.numel()
        h = 1.96 * self.z.std().item() / math.sqrt(n) if n > 1 else 0.0
        return self.mean() - h, self.mean() + h


@torch.no_grad()
def hindsight_bound(
    env: EnvBase,
    n_episodes: int,
    seed: int,
    depth: int | None = None,
    chunk: int = 65_536,
    max_rows: int = 2_000_000,
) -> HindsightBound:
    """An upper bound of every HEL policy's expected return from the env's start
    distribution, for ``simulator_mode=sample`` where :func:`solve` is intractable: the
    perfect-information relaxation (Brown, Smith & Sun 2010, with no penalty).

    **The relaxation.** Write one turn of the env as ``s' = f(s, a, U_t)``: every uniform
    the step draws (HEL's look and take-out, the simulator's belief/action/DA draws, ELD's
    location guess, the mishearing) is a slot of one vector ``U_t`` per turn. Draw
    ``ω = (U_1, ..., U_M)`` iid per episode. Any HEL policy π, whatever it observes and
    remembers, uses each ``U_t`` once, at turn t, and only after it chose ``a_t``; so its
    return ``R(π, ω)`` has the env's law, and ``R(π, ω) <= Z(ω) = max`` over action
    sequences of the return with ``ω`` known in advance. Hence
    ``V^π(s0) = E R(π, ω) <= E Z(ω)`` for every π: ``E[Z]`` is an upper bound of the optimum
    of the simulated MDP, partially observed or not (it is loose: the oracle knows ELD's
    draws, so it may pick the turn and the wording ELD will affirm).

    **Computing Z.** For a fixed ``ω`` the env is deterministic; each depth's nodes (an
    episode's distinct states, merged over :data:`UNREAD_COLS`; nodes of one episode at one
    turn share ``U_t``, so merging keeps the relaxation) are expanded by every allowed pair,
    through the env's own step with its draws taken from ``ω`` (:class:`_CommonDraws`).
    Moves breaking a precondition are left out under the penalty (they do the no-op at a
    reward ``-z`` no better, path by path) and the mask. With ``reward.step <= 0`` and
    ``success >= failure`` the best path is the earliest success (a persona that gives up
    ends the episode as a failure: no better), so ``Z = (k-1)·step +
    success`` at the first depth k where some path succeeds, ``(M-1)·step + failure`` if none
    can by M, and, for an episode still open at ``depth``, ``depth·step + success`` (the
    best return still possible): an upper bound in every case. ``depth`` None: up to the
    env's M; a depth whose (node, pair) rows would pass ``max_rows`` is not expanded (its
    episodes stay open). ``E[Z]`` is estimated on
    ``n_episodes`` start states of the env's seeded reset (those :func:`start_states` gives)
    with a normal 95% interval.

    Raises:
        ValueError: a reward config for which the earliest success is not the best return,
            ``n_episodes`` or ``depth`` < 1.
        TypeError: the env is not a FindEnv with only the transforms :func:`solve` knows.
    """
    if depth is not None and depth < 1:
        raise ValueError(f"depth = {depth!r}: expected >= 1 or None")
    model = _model(env)
    base = model.base
    r = base.reward_cfg
    if r.step > 0 or r.success < r.failure:
        raise ValueError(
            f"reward (step {r.step}, success {r.success}, failure {r.failure}): the hindsight "
            "bound needs step <= 0 and success >= failure (the earliest success is the best)"
        )
    M = base.cfg.max_turns
    t0 = time.perf_counter()
    starts = start_states(env, n_episodes, seed)
    turn0 = int(starts[0, Col.TURN])
    gen = torch.Generator().manual_seed(seed)
    draws = _CommonDraws(base, torch.zeros(0))
    draws.table = torch.rand(n_episodes, M, draws.width, generator=gen)
    first = torch.zeros(n_episodes, dtype=torch.long)
    states, ep = lumped(starts), torch.arange(n_episodes)
    nodes: list[int] = []
    mishear = torch.tensor([model.p_ot, model.p_l])
    P = base.n_pairs
    k = 0  # the depths searched
    for d in range(1, min(depth or M, M - turn0) + 1):
        if not states.shape[0]:
            break
        if model.preconditions:
            allowed = base.observe(states)["action_mask"]
        else:
            allowed = torch.ones(states.shape[0], P, dtype=torch.bool)
        xs, pairs = allowed.nonzero(as_tuple=True)
        if xs.numel() > max_rows:
            log.info("optimum: hindsight depth %d: %d rows, not expanded", d, xs.numel())
            break
        k = d
        nodes.append(states.shape[0])
        next_states, next_ep = [], []
        for lo in range(0, xs.numel(), chunk):
            x = xs[lo : lo + chunk]
            st = states.index_select(0, x).contiguous()
            n = st.shape[0]
            td = TensorDict({"state": st, "action": pairs[lo : lo + chunk]}, batch_size=[n])
            if model.p_ot or model.p_l:
                td.set(MISHEAR, mishear.expand(n, 2))
            draws.ep = ep.index_select(0, x)
            draws.turn = st[:, Col.TURN].long()
            with draws.patched():
                out = base._step(td)
            won = out.get("terminated").squeeze(1)
            hit = draws.ep[won]
            first[hit[first.index_select(0, hit) == 0]] = k
            live = ~out.get("done").squeeze(1)
            next_states.append(lumped(out.get("state")[live]))
            next_ep.append(draws.ep[live])
        st, e = torch.cat(next_states), torch.cat(next_ep)
        keep = first.index_select(0, e) == 0  # an episode with a success is settled
        both = torch.unique(torch.cat([e[keep].unsqueeze(1), st[keep].long()], 1), dim=0)
        ep, states = both[:, 0], both[:, 1:].to(starts.dtype).contiguous()
        log.info(
            "optimum: hindsight depth %d: %d nodes, %d episodes settled (%.1f s)",
            k,
            nodes[-1],
            int((first > 0).sum()),
            time.perf_counter() - t0,
        )
    open_ = torch.zeros(n_episodes, dtype=torch.bool)
    open_[ep] = True
    open_ &= first == 0
    z = torch.full((n_episodes,), (M - turn0 - 1) * r.step + r.failure)  # no success by M
    z = torch.where(first > 0, (first - 1) * r.step + r.success, z)
    z = torch.where(open_, k * r.step + r.success, z)
    return HindsightBound(z, first, open_, k, nodes, time.perf_counter() - t0)
