"""Guard synthesis, chi_{n+1}: a linear predicate that contains every novel sample.

Two stages, as the issue asks:

1. A bounding box over the real mode variables (rounded outward to a decimal grid, so it still
   contains every sample) and, for each enumerated variable, the members seen.
2. An LP-separating half-space ``w . x + c >= 0`` that keeps every novel sample (a hard constraint)
   and cuts away as many known-partition samples inside the box as it can (a hinge loss on them).

The LP is solved with Z3's ``Optimize`` over exact rationals rather than scipy's ``linprog``: the
rule file's numbers are exact rationals inside the checker, and containment of the samples is a
hard guarantee here, so the solution must satisfy it exactly; a floating-point LP solution can miss a
sample by 1e-9 once it is printed. Z3 solves it exactly, and the LP is small
(a handful of variables, a few hundred samples). Containment is re-checked exactly after the
coefficients are rounded for printing.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from fractions import Fraction

from numerla_dsl.rational import rational_text
from numerla_dsl.ir import And, Cmp, Const, EnumIn, EnumVar, Linear, Or, Pred, RealVar, RulesetIR

ModeSample = Mapping[str, float | str]

_LP_MAX_KNOWN = 400  # known samples fed to the LP (a seeded subsample beyond this)
_COEFF_BOUND = 1000  # |w_j| <= bound keeps the LP bounded and the printed numbers short


@dataclass(frozen=True)
class HalfSpace:
    """``sum(coeffs[v] * v) + const >= 0``."""

    coeffs: dict[str, Fraction]
    const: Fraction

    def value(self, mode: ModeSample) -> Fraction:
        return sum((c * _exact(mode[v]) for v, c in self.coeffs.items()), self.const)

    def holds(self, mode: ModeSample) -> bool:
        return self.value(mode) >= 0


@dataclass(frozen=True)
class OutsideOld:
    """``var > bound`` (side "hi") or ``var < bound`` (side "lo"): beyond the old declared range."""

    var: str
    side: str  # "hi" | "lo"
    bound: Fraction

    def holds(self, mode: ModeSample) -> bool:
        x = _exact(mode[self.var])
        return x > self.bound if self.side == "hi" else x < self.bound

    def to_source(self) -> str:
        return f"{self.var} {'>' if self.side == 'hi' else '<'} {rational_text(self.bound, source=True)}"


@dataclass(frozen=True)
class Guard:
    """The new partition's judgment, a conjunction of:

    * ``box``: per real variable an optional lower and upper face (None: no face on that side);
    * ``members``: per enumerated variable the members seen (absent: any member);
    * ``outside``: a disjunction of "beyond the old declared range" atoms, present when every novel
      sample was out of the old mode space, so that the new rule never changes the old function on
      its old domain;
    * ``halfspace``: an optional LP-separating half-space.
    """

    box: dict[str, tuple[Fraction | None, Fraction | None]]
    members: dict[str, tuple[str, ...]]
    outside: tuple[OutsideOld, ...] = ()
    halfspace: HalfSpace | None = None
    # cuts added by partition refinement: (variable, "<" or ">=", threshold)
    splits: tuple[tuple[str, str, Fraction], ...] = ()
    novel_count: int = 0
    known_in_box: int = 0  # known samples inside the guard before the half-space
    known_excluded_by_halfspace: int = 0
    notes: list[str] = field(default_factory=list)

    def contains(self, mode: ModeSample, *, skip: tuple[str, str] | None = None) -> bool:
        """Exact (rational) membership; a missing variable is not contained. ``skip`` leaves one
        box face out (used while relaxing the faces)."""
        try:
            for v, (lo, hi) in self.box.items():
                x = _exact(mode[v])
                if lo is not None and (v, "lo") != skip and x < lo:
                    return False
                if hi is not None and (v, "hi") != skip and x > hi:
                    return False
            for v, allowed in self.members.items():
                if _member_name(mode[v], None) not in allowed:
                    return False
            if self.outside and not any(o.holds(mode) for o in self.outside):
                return False
            for v, op, t in self.splits:
                x = _exact(mode[v])
                if (x < t) != (op == "<"):
                    return False
            return self.halfspace is None or self.halfspace.holds(mode)
        except (KeyError, TypeError, ValueError, OverflowError, IndexError):
            return False

    def atoms_source(self) -> list[str]:
        """The conjuncts as SSC source, in a stable order (outside, box, members, half-space)."""
        parts: list[str] = []
        if self.outside:
            text = " or ".join(o.to_source() for o in self.outside)
            parts.append(f"({text})" if len(self.outside) > 1 else text)
        for v, (lo, hi) in self.box.items():
            if lo is not None and hi is not None:
                parts.append(f"{rational_text(lo, source=True)} <= {v} <= {rational_text(hi, source=True)}")
            elif lo is not None:
                parts.append(f"{v} >= {rational_text(lo, source=True)}")
            elif hi is not None:
                parts.append(f"{v} <= {rational_text(hi, source=True)}")
        for v, allowed in self.members.items():
            parts.append(f"{v} in {{{', '.join(allowed)}}}")
        if self.halfspace is not None:
            parts.append(linear_source(self.halfspace.coeffs, self.halfspace.const) + " >= 0")
        parts += [f"{v} {op} {rational_text(t, source=True)}" for v, op, t in self.splits]
        return parts

    def split(self, var: str, threshold: Fraction) -> tuple["Guard", "Guard"]:
        """The two halves ``var < threshold`` and ``var >= threshold`` (exact complements)."""
        lo = replace(self, splits=self.splits + ((var, "<", threshold),), notes=list(self.notes))
        hi = replace(self, splits=self.splits + ((var, ">=", threshold),), notes=list(self.notes))
        return lo, hi

    def to_source(self) -> str:
        """The guard as an SSC predicate (mode variables only)."""
        parts = self.atoms_source()
        return " and ".join(parts) if parts else "true"

    def to_pred(self) -> Pred:
        """The guard as an IR predicate (for the placement and overlap checks)."""
        args: list[Pred] = []
        if self.outside:
            outs: list[Pred] = [
                Cmp(expr=Linear(coeffs={o.var: Fraction(1)}, const=-o.bound), op=">" if o.side == "hi" else "<")
                for o in self.outside
            ]
            args.append(outs[0] if len(outs) == 1 else Or(args=outs))
        for v, (lo, hi) in self.box.items():
            if lo is not None:
                args.append(Cmp(expr=Linear(coeffs={v: Fraction(1)}, const=-lo), op=">="))
            if hi is not None:
                args.append(Cmp(expr=Linear(coeffs={v: Fraction(1)}, const=-hi), op="<="))
        for v, allowed in self.members.items():
            args.append(EnumIn(var=v, members=list(allowed)))
        if self.halfspace is not None:
            args.append(Cmp(expr=Linear(coeffs=dict(self.halfspace.coeffs), const=self.halfspace.const), op=">="))
        for v, op, t in self.splits:
            args.append(Cmp(expr=Linear(coeffs={v: Fraction(1)}, const=-t), op=op))
        if not args:
            return Const(value=True)
        return args[0] if len(args) == 1 else And(args=args)


def synthesize_guard(
    ir: RulesetIR,
    novel: Sequence[ModeSample],
    known: Sequence[ModeSample] = (),
    *,
    decimals: int = 2,
    relax: bool = True,
    use_halfspace: bool = True,
    timeout_ms: int = 20_000,
    seed: int = 0,
) -> Guard:
    """chi_{n+1} for the samples ``novel``, against the known partitions' samples ``known``.

    1. The bounding box of ``novel`` (rounded outward), the members seen, and, when every novel
       sample is outside ``ir``'s declared mode space, the "beyond the old range" disjunction.
    2. With ``relax``, each face of the box moves outward as far as it can without taking in a
       known sample (to the range's edge, where the face is dropped, or halfway to the nearest known
       sample it would take in: an axis-aligned maximum margin), so the guard generalises beyond the
       exact values seen.
    3. With ``use_halfspace``, an LP half-space cuts away known samples still inside the guard.

    ``ir`` is the *old* ruleset (its ranges say what was known). Every novel sample is inside the
    returned guard, exactly; ``ValueError`` when ``novel`` is empty.
    """
    if not novel:
        raise ValueError("guard synthesis needs at least one novel sample")
    reals = [v for v in ir.mode if isinstance(v, RealVar)]
    enums = [v for v in ir.mode if isinstance(v, EnumVar)]
    box: dict[str, tuple[Fraction | None, Fraction | None]] = {}
    for var in reals:
        xs = [_exact(s[var.name]) for s in novel]
        box[var.name] = (_round_down(min(xs), decimals), _round_up(max(xs), decimals))
    members: dict[str, tuple[str, ...]] = {}
    for var in enums:
        seen = {_member_name(s[var.name], var.members) for s in novel}
        if set(var.members) - seen:  # a set that is every member says nothing; leave it out
            members[var.name] = tuple(m for m in var.members if m in seen)
    outside = _outside_old(reals, novel)
    guard = Guard(box=box, members=members, outside=outside, novel_count=len(novel))
    if relax:
        guard = _relax_faces(guard, reals, known, decimals)
    inside = [k for k in known if guard.contains(k)]
    guard = replace(guard, known_in_box=len(inside), notes=list(guard.notes))
    if not use_halfspace or not inside:
        return guard
    names = [v.name for v in reals]
    halfspace = _separating_halfspace(names, novel, inside, timeout_ms=timeout_ms, seed=seed)
    if halfspace is None:
        guard.notes.append("half-space: the LP gave no solution in time; box only")
        return guard
    excluded = sum(1 for k in inside if not halfspace.holds(k))
    if excluded == 0:
        guard.notes.append("half-space: cuts no known sample out of the box; box only")
        return guard
    result = replace(guard, halfspace=halfspace, known_excluded_by_halfspace=excluded)
    assert all(result.contains(s) for s in novel), "guard synthesis lost a novel sample"
    return result


def _outside_old(reals: list[RealVar], novel: Sequence[ModeSample]) -> tuple[OutsideOld, ...]:
    """The old-range violations shared by the samples: one atom if one is common to all of them,
    else the disjunction of all seen; empty if some sample was inside the old ranges."""
    per_sample: list[set[tuple[str, str]]] = []
    for s in novel:
        hits: set[tuple[str, str]] = set()
        for v in reals:
            x = _exact(s[v.name])
            if x > v.hi:
                hits.add((v.name, "hi"))
            elif x < v.lo:
                hits.add((v.name, "lo"))
        if not hits:
            return ()
        per_sample.append(hits)
    bounds = {v.name: (v.lo, v.hi) for v in reals}
    order = [(v.name, side) for v in reals for side in ("hi", "lo")]
    common = set.intersection(*per_sample)
    chosen = [k for k in order if k in common][:1] or [k for k in order if any(k in h for h in per_sample)]
    return tuple(
        OutsideOld(name, side, bounds[name][1] if side == "hi" else bounds[name][0]) for name, side in chosen
    )


def _relax_faces(
    guard: Guard, reals: list[RealVar], known: Sequence[ModeSample], decimals: int
) -> Guard:
    box = dict(guard.box)
    outside = {(o.var, o.side): o.bound for o in guard.outside} if len(guard.outside) == 1 else {}
    for var in reals:
        for side in ("lo", "hi"):
            lo, hi = box[var.name]
            face = lo if side == "lo" else hi
            if face is None:
                continue
            current = replace(guard, box=box)
            beyond = []
            for k in known:
                if not current.contains(k, skip=(var.name, side)):
                    continue
                x = _exact(k[var.name])
                if (side == "lo" and x < face) or (side == "hi" and x > face):
                    beyond.append(x)
            if not beyond:
                new_face = None
            else:
                nearest = max(beyond) if side == "lo" else min(beyond)
                half = (face + nearest) / 2
                new_face = _round_up(half, decimals) if side == "lo" else _round_down(half, decimals)
                if (side == "lo" and not nearest < new_face <= face) or (side == "hi" and not face <= new_face < nearest):
                    new_face = face
            # a face that the single "beyond the old range" atom already implies says nothing
            if side == "lo" and new_face is not None and (var.name, "hi") in outside and new_face <= outside[(var.name, "hi")]:
                new_face = None
            if side == "hi" and new_face is not None and (var.name, "lo") in outside and new_face >= outside[(var.name, "lo")]:
                new_face = None
            box[var.name] = (new_face, hi) if side == "lo" else (lo, new_face)
    box = {v: faces for v, faces in box.items() if faces != (None, None)}
    guard = replace(guard, box=box)
    # an enumeration restriction goes too when lifting it takes in no known sample
    for name in list(guard.members):
        rest = {v: m for v, m in guard.members.items() if v != name}
        lifted = replace(guard, members=rest)
        if sum(lifted.contains(k) for k in known) == sum(guard.contains(k) for k in known):
            guard = lifted
    return guard


def _separating_halfspace(
    names: list[str],
    novel: Sequence[ModeSample],
    known: Sequence[ModeSample],
    *,
    timeout_ms: int,
    seed: int,
) -> HalfSpace | None:
    """Soft-margin LP: novel w.x + c >= 1 (hard), known w.x + c <= -1 + s_k, min sum s_k."""
    import random

    import z3

    from numerla_dsl.analysis.smt import ModelValueError

    if len(known) > _LP_MAX_KNOWN:
        known = random.Random(seed).sample(list(known), _LP_MAX_KNOWN)
    opt = z3.Optimize()
    opt.set("timeout", timeout_ms)
    w = {n: z3.Real(f"w_{n}") for n in names}
    c = z3.Real("c")
    for n in names:
        opt.add(w[n] >= -_COEFF_BOUND, w[n] <= _COEFF_BOUND)
    opt.add(c >= -(_COEFF_BOUND * 1000), c <= _COEFF_BOUND * 1000)

    def affine(sample: ModeSample) -> z3.ArithRef:
        return z3.Sum([w[n] * _z3_rational(sample[n]) for n in names]) + c

    for s in _dedupe(novel, names):
        opt.add(affine(s) >= 1)
    slacks = []
    for i, s in enumerate(_dedupe(known, names)):
        sk = z3.Real(f"s_{i}")
        opt.add(sk >= 0, affine(s) <= -1 + sk)
        slacks.append(sk)
    opt.minimize(z3.Sum(slacks))
    try:  # a Z3 error or a model without numbers is no half-space (the caller has a fallback)
        if opt.check() != z3.sat:
            return None
        model = opt.model()
        coeffs = {n: _from_z3(model.eval(w[n], model_completion=True)) for n in names}
        const = _from_z3(model.eval(c, model_completion=True))
    except (z3.Z3Exception, ModelValueError):
        return None
    return _round_halfspace(coeffs, const, novel)


def _round_halfspace(
    coeffs: dict[str, Fraction], const: Fraction, novel: Sequence[ModeSample]
) -> HalfSpace:
    """Shorter numbers for the reader, kept only if every novel sample stays inside (exactly)."""
    exact = HalfSpace({n: q for n, q in coeffs.items() if q != 0}, const)
    scale = max((abs(q) for q in exact.coeffs.values()), default=Fraction(1)) or Fraction(1)
    for digits in (2, 3, 4, 6):
        cs = {n: _round_nearest(q / scale, digits) for n, q in exact.coeffs.items()}
        cs = {n: q for n, q in cs.items() if q != 0}
        # the margin is >= 1/scale after normalising; rounding the constant down keeps it
        candidate = HalfSpace(cs, _round_down(const / scale, digits))
        if all(candidate.holds(s) for s in novel):
            return candidate
    return exact


def _dedupe(samples: Sequence[ModeSample], names: list[str]) -> list[ModeSample]:
    seen: set[tuple[float, ...]] = set()
    out = []
    for s in samples:
        key = tuple(float(s[n]) for n in names)
        if key not in seen:
            seen.add(key)
            out.append(s)
    return out


def _exact(x: float | int | str | Fraction) -> Fraction:
    if isinstance(x, Fraction):
        return x
    if isinstance(x, str):
        raise TypeError(f"expected a number, got {x!r}")
    f = float(x)
    if not math.isfinite(f):
        raise ValueError(f"non-finite value {x!r}")
    return Fraction(f)


def _member_name(x: float | int | str, members: Sequence[str] | None) -> str:
    """Enumerated values come as names (mappings) or member indices (vectors, given ``members``)."""
    if isinstance(x, str):
        return x
    if members is None:
        raise TypeError(f"an enumerated value must be a member name here, got {x!r}")
    return list(members)[int(x)]


def _z3_rational(x: float | str) -> object:
    import z3

    q = _exact(x)
    return z3.RealVal(f"{q.numerator}/{q.denominator}")


def _from_z3(v: object) -> Fraction:
    """A model value as a Fraction: `smt.rational` (numerals only; `ModelValueError` otherwise)."""
    from numerla_dsl.analysis.smt import rational

    return rational(v)  # type: ignore[arg-type]


def _round_down(q: Fraction, decimals: int) -> Fraction:
    step = Fraction(1, 10**decimals)
    return math.floor(q / step) * step


def _round_up(q: Fraction, decimals: int) -> Fraction:
    step = Fraction(1, 10**decimals)
    return math.ceil(q / step) * step


def _round_nearest(q: Fraction, decimals: int) -> Fraction:
    step = Fraction(1, 10**decimals)
    return round(q / step) * step


def linear_source(coeffs: Mapping[str, Fraction], const: Fraction) -> str:
    """``a*x + b*y + c`` as SSC source, with the signs folded in."""
    terms: list[str] = []
    for name, q in coeffs.items():
        if q == 0:
            continue
        mag = abs(q)
        body = name if mag == 1 else f"{rational_text(mag, source=True)} * {name}"
        terms.append(("- " if q < 0 else "+ ") + body)
    if const != 0 or not terms:
        terms.append(("- " if const < 0 else "+ ") + rational_text(abs(const), source=True))
    text = " ".join(terms)
    return text[2:] if text.startswith("+ ") else "-" + text[2:]
