"""The supported fragment (Problem 1) and its decomposition (Lemma 1, Theorem 1).

Size: about 650 lines: the fragment check, the decomposition rules of every operator form
and their error messages (which name the sub-formula outside the fragment) belong together,
as the paper's Lemma 1 and Theorem 1 do.

Fragment. The paper's eq. (5) has ``psi ::= true | mu | !mu | psi & psi``; here a ``psi`` may
be any Boolean combination of predicates (``~``, ``&``, ``|``, ``->``), which the formula's
negation normal form (:func:`~stlcontrol.stl.nnf.normalise`) brings to a tree of ``&`` and
``|`` over literals (a predicate, a negated predicate, ``true``)::

    psi ::= true | mu | !mu | psi & psi | psi | psi
    phi ::= F[a,b] psi | G[a,b] psi | psi U[a,b] psi | phi & phi
          | (phi_1 | ... | phi_k)            (a choice between tasks, see below)

A task keeps its ``psi`` as the list of its top-level conjuncts: each is a literal (one term
of the controller, as in the paper) or a tree with a disjunction in it (one composed term,
see :mod:`stlcontrol.control.terms`). ``F[a,b] p | F[a,b] q`` is first rewritten to
``F[a,b] (p | q)`` (exact), and a negation in front of F or G is pushed through by duality.

Membership is a local rule on each node combined up the tree: :func:`check_fragment` walks
the top-level conjunction of the normal form, then each temporal operand must be a ``psi``.
The first node that breaks a rule is reported with its text, its position in the source (when
parsed) and why.

Choices. A top-level conjunct that is a disjunction of task conjunctions
(``F[0,10] A | G[0,20] B``) is a :class:`Choice`: each branch is decomposed with the same rules,
its tasks tagged ``choice`` / ``branch_of``; the supervisor pursues one branch per choice
(:mod:`stlcontrol.control.supervisor.choices`). A choice inside a branch is refused.

Until operands. Besides Boolean operands, ``p U[a,b] F[c,d] q`` (Eventually half
``F[a+c, b+d] q``), ``p U[a,b] G[c,d] q`` (a reach-and-stay half) and ``G[c,d] p U[a,b] q``
(Always half ``G[c, b+d] p``, never released early) are decomposed; see :func:`_until_rows`.

Until rewriting. Under the paper's own Until (phi1 checked on [t+a, t']),
``G[a,b] psi1 & F[a,b] psi2`` implies ``psi1 U[a,b] psi2``. Under the standard Until (phi1
checked on [t, t']) it does not when a > 0: psi1 may fail on [0, a). The sound rewriting for
the standard semantics is ``G[0,b] psi1 & F[a,b] psi2``. Both rewritings are conservative:
they ask psi1 to hold until b, not only until psi2 first holds.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

from ..errors import FragmentError, STLTypeError, caret_excerpt
from .ast import (
    UNTIL_SEMANTICS,
    Always,
    And,
    Eventually,
    Formula,
    Implies,
    Not,
    Or,
    Predicate,
    TrueF,
    Until,
    check_until,
    conjuncts,
)
from .expr import Const, Expr
from .nnf import is_boolean, normalise

UntilSemantics = Literal["standard", "paper"]
#: The accepted ``until`` values (one definition: :data:`stlcontrol.stl.ast.UNTIL_SEMANTICS`).
UNTIL_CHOICES = UNTIL_SEMANTICS


@dataclass(frozen=True)
class Task:
    """One Eventually or Always task ``F[a,b] (mu_1 & ... & mu_k)`` / ``G[a,b] (...)``.

    Attributes
    ----------
    kind : "eventually" or "always"
    a, b : float
        The interval in seconds.
    predicates : tuple of Formula
        The top-level conjuncts of ``psi``: each a literal (:class:`Predicate`,
        ``Not(Predicate)``, :class:`TrueF`) or a Boolean tree in negation normal form with a
        disjunction in it (:func:`is_literal` tells them apart).
    name : str
        The ``let`` label of the source sub-formula, or a generated name (``F1``, ``G2``).
    origin : "eventually", "always", "until", "reach_stay", "recurrence", "stay" or "branch"
        ``until`` when the task is one half of a rewritten Until; ``reach_stay`` for
        ``F[a,b] G[c,d] p`` (and ``F[a,b] (G[c,d] p1 | G[c,d] p2 | ...)``), ``recurrence`` for
        ``G[a,b] F[c,d] p``: both are decided at run time (see below).
    source : Formula
        The top-level conjunct of the original formula this task came from.
    dwell : float
        Reach and stay: ``F[a,b] G[c,d] p`` is the task "reach p in ``[a+c, b+c]``" (this
        task's window) with ``dwell = d - c``; once p first holds at ``t*`` in the window, the
        supervisor commits to ``G[t*, t*+dwell] p`` (p holds on ``[t+c, t+d]`` for
        ``t = t* - c`` in ``[a, b]``: the original holds).
    branches : tuple of tuple of Formula
        For a reach-and-stay choice ``F[a,b] (G[c,d] p1 | ... )``: the conjuncts of every
        ``p_j``; the commitment picks one branch (empty: the one branch is ``predicates``).
    recur : (c, d, b_outer) or None
        Recurrence ``G[a,b] F[c,d] p``: a chain of Eventually tasks; the first has this task's
        window ``[a+c, a+d]``; when one is met at ``t_i`` the next has ``[t_i + dt,
        t_i + d - c]``, until ``t_i - c >= b`` (every ``t`` in ``[a, b]`` then has a ``t_i``
        in ``[t+c, t+d]``).
    choice, branch_of : int or None
        For a task of a choice between tasks (a top-level disjunction of task conjunctions,
        e.g. ``F[0,10] A | G[0,20] B``): the position of the choice's top-level conjunct
        (its :attr:`Choice.index`) and the branch (0-based) the task belongs to; None for a
        task that must always hold. The supervisor pursues and enforces the tasks of one
        branch per choice (:mod:`stlcontrol.control.supervisor.choices`).
    parent, part : str or None, int or None
        For a task derived by the controller from an Eventually task (origin ``stay``: the
        barrier that keeps a reach-and-stay branch during its dwell; origin ``branch``: the
        objective pseudo-task of one branch of a choice): the name of that Eventually task
        and the branch (0-based). None for the tasks of a decomposition.
    partner : str or None
        For the two halves of an Until: the name of the other half (the left half's
        partner is the right half and the other way round); None otherwise.
    """

    kind: Literal["eventually", "always"]
    a: float
    b: float
    predicates: tuple[Formula, ...]
    name: str
    origin: Literal["eventually", "always", "until", "reach_stay", "recurrence", "stay",
                    "branch"]
    source: Formula = field(compare=False, repr=False)
    dwell: float = 0.0
    branches: tuple[tuple[Formula, ...], ...] = ()
    recur: tuple[float, float, float] | None = None
    choice: int | None = None
    branch_of: int | None = None
    parent: str | None = field(default=None, compare=False)
    part: int | None = field(default=None, compare=False)
    partner: str | None = field(default=None, compare=False)

    @property
    def h_exprs(self) -> tuple[Expr, ...]:
        """Predicate functions whose minimum is the robustness of the conjunction.

        Only for tasks whose conjuncts are all literals; a tree conjunct has no single
        expression (its value is composed by :mod:`stlcontrol.control.terms`).
        """
        out = []
        for p in self.predicates:
            if not is_literal(p):
                raise STLTypeError(f"task {self.name!r}: conjunct `{p}` is a Boolean tree, not a"
                                " literal; compose it with stlcontrol.control.terms.compose")
            out.append(literal_h(p))
        return tuple(out)

    @property
    def is_conjunction(self) -> bool:
        """True when every conjunct is a literal (the paper's fragment)."""
        return all(is_literal(p) for p in self.predicates)

    @property
    def psi(self) -> Formula:
        """The conjunction as one formula."""
        return self.predicates[0] if len(self.predicates) == 1 else And(self.predicates)

    @property
    def branch_psis(self) -> tuple[Formula, ...]:
        """Each branch of a reach-and-stay choice as one formula (one branch: ``psi``)."""
        if not self.branches:
            return (self.psi,)
        return tuple(b[0] if len(b) == 1 else And(b) for b in self.branches)

    @property
    def formula(self) -> Formula:
        """``F[a,b] psi`` or ``G[a,b] psi``; the nested forms for reach-and-stay and
        recurrence tasks (equivalent to the source conjunct)."""
        if self.dwell > 0:
            stays = [Always(p, 0.0, self.dwell) for p in self.branch_psis]
            body = stays[0] if len(stays) == 1 else Or(tuple(stays))
            return Eventually(body, self.a, self.b)
        if self.recur is not None:
            c, d, b_outer = self.recur
            return Always(Eventually(self.psi, c, d), self.a - c, b_outer)
        cls = Eventually if self.kind == "eventually" else Always
        return cls(self.psi, self.a, self.b)

    def __str__(self) -> str:
        return f"{self.name}: {self.formula}"


def is_literal(node: Formula) -> bool:
    """A predicate, a negated predicate, or ``true``."""
    return isinstance(node, Predicate | TrueF) or (
        isinstance(node, Not) and isinstance(node.operand, Predicate))


def literal_h(node: Formula) -> Expr:
    """The predicate function of a literal: ``h``, ``-h`` for a negation, 1 for ``true``
    (the paper's rho(True) = 1)."""
    if isinstance(node, Predicate):
        return node.h
    if isinstance(node, Not) and isinstance(node.operand, Predicate):
        return -node.operand.h
    if isinstance(node, TrueF):
        return Const(1.0)
    raise TypeError(f"`{node}` is not a literal")


@dataclass(frozen=True)
class Choice:
    """A choice between tasks: a top-level conjunct ``B_0 | B_1 | ...`` whose branches are
    conjunctions of tasks.

    Attributes
    ----------
    index : int
        Position of the conjunct in the top-level conjunction (1-based; the ``choice`` field
        of its tasks, and the number in generated names ``F<index>b<branch>``).
    n_branches : int
    source : Formula
        The disjunction (after negation normal form).
    """

    index: int
    n_branches: int
    source: Formula = field(compare=False, repr=False)


@dataclass(frozen=True)
class Decomposition:
    """``phi = phi_F & phi_G`` (eq. 7): the Eventually tasks and the Always tasks.

    With choices (:class:`Choice`), the tasks of every branch are in ``eventually`` and
    ``always`` too, tagged with ``choice`` / ``branch_of``: the supervisor decides at run time
    which branch is pursued.
    """

    eventually: tuple[Task, ...]
    always: tuple[Task, ...]
    until: str
    original: Formula = field(repr=False)
    choices: tuple[Choice, ...] = ()

    @property
    def tasks(self) -> tuple[Task, ...]:
        return self.eventually + self.always

    def branch_tasks(self, choice: int, branch: int) -> tuple[Task, ...]:
        """The tasks of one branch of a choice (Eventually ones first)."""
        return tuple(t for t in self.tasks if t.choice == choice and t.branch_of == branch)

    @property
    def formula(self) -> Formula:
        """The rewritten formula ``phi_F & phi_G`` (implies the original, see module doc); a
        choice is the disjunction of its branches' task conjunctions (whichever branch the
        run takes)."""
        parts: list[Formula] = [t.formula for t in self.tasks if t.choice is None]
        for c in self.choices:
            branches = []
            for j in range(c.n_branches):
                fs = [t.formula for t in self.branch_tasks(c.index, j)]
                branches.append(fs[0] if len(fs) == 1 else And(tuple(fs)))
            parts.append(Or(tuple(branches)))
        return parts[0] if len(parts) == 1 else And(tuple(parts))

    def __str__(self) -> str:
        def line(t: Task) -> str:
            tag = "" if t.choice is None else f"  [choice {t.choice}, branch {t.branch_of}]"
            return f"  {t}{tag}"

        lines = [f"Eventually part ({len(self.eventually)} tasks):"]
        lines += [line(t) for t in self.eventually] or ["  (none)"]
        lines.append(f"Always part ({len(self.always)} tasks):")
        lines += [line(t) for t in self.always] or ["  (none)"]
        for c in self.choices:
            lines.append(f"Choice {c.index} (one branch is pursued, decided at run time):")
            for j in range(c.n_branches):
                names = ", ".join(t.name for t in self.branch_tasks(c.index, j))
                lines.append(f"  branch {j}: {names}")
        lines.append(f"Until rewriting: {self.until} semantics")
        return "\n".join(lines)


def _where(node: Formula, text: str | None) -> str:
    if node.span is None:
        return ""
    line, col, start, end = node.span
    out = f" at line {line}, column {col}"
    if text:
        width = max(1, (end - start)) if end is not None and start is not None else 1
        first_line_len = len(text.splitlines()[line - 1]) - col + 1 if text.splitlines() else 1
        out += "\n" + caret_excerpt(text, line, col, min(width, max(1, first_line_len)))
    return out


def _fail(node: Formula, why: str, hint: str, text: str | None) -> FragmentError:
    return FragmentError(
        f"sub-formula `{node}` is outside the supported fragment{_where(node, text)}\n"
        f"  why: {why}\n  fix: {hint}"
    )


def _psi_parts(node: Formula, text: str | None) -> tuple[Formula, ...]:
    """Top-level conjuncts of a ``psi`` in NNF (literals or Boolean trees), or raise naming
    the bad node."""
    if isinstance(node, Predicate | TrueF):
        return (node,)
    if isinstance(node, Not):
        if isinstance(node.operand, Predicate):
            return (node,)
        if isinstance(node.operand, TrueF):
            raise _fail(node, "'false' (not true) can never be satisfied", "remove it", text)
        _check_boolean(node.operand, text)  # names a nested temporal operator if any
        raise _fail(node, f"unsupported negation of {type(node.operand).__name__}",
                    "push the negation into the predicates", text)
    if isinstance(node, And):
        out: list[Formula] = []
        for c in node.operands:
            out.extend(_psi_parts(c, text))
        return tuple(out)
    if isinstance(node, Or):
        _check_boolean(node, text)
        return (node,)
    _check_boolean(node, text)
    raise _fail(node, f"unsupported node {type(node).__name__}", "rewrite the formula", text)


def _check_boolean(node: Formula, text: str | None) -> None:
    """Raise naming the first temporal operator inside a Boolean operand."""
    for sub in node.walk():
        if isinstance(sub, Eventually | Always | Until):
            raise _fail(
                sub,
                "nested temporal operators are not in the fragment (temporal operators apply"
                " only to Boolean combinations of predicates)",
                "flatten the nesting by hand where you can (F[a,b] G[0,0] p is F[a,b] p), or"
                " use the MILP baseline",
                text,
            )


def check_fragment(phi: Formula, text: str | None = None) -> None:
    """Raise :class:`FragmentError` naming the first sub-formula outside the fragment."""
    if not isinstance(phi, Formula):
        raise STLTypeError(f"check_fragment() needs a formula, got {type(phi).__name__}: {phi!r}")
    _decompose_conjuncts(phi, "standard", text)


def _decompose_conjuncts(phi: Formula, until: str, text: str | None):
    check_until(until, "until")
    ev: list[tuple] = []
    al: list[tuple] = []
    choices: list[Choice] = []
    phi = normalise(phi)
    for idx, node in enumerate(conjuncts(phi), 1):
        if isinstance(node, Or) and not is_boolean(node):
            choices.append(_choice(node, idx, until, text, ev, al))
            continue
        _conjunct_tasks(node, idx, until, text, ev, al)
    return ev, al, tuple(choices)


def _conjunct_tasks(node: Formula, idx: int, until: str, text: str | None, ev: list,
                    al: list, extra: dict | None = None) -> None:
    """Append the task tuples of one conjunct (not a choice) to ``ev`` and ``al``.

    A tuple is ``(node, a, b, preds, origin, idx[, extra])``; ``extra`` holds Task keyword
    fields, plus ``name`` / ``key`` for the tasks of a choice's branch (see :func:`_choice`).
    """
    more = dict(extra or {})

    def add(out: list, row: tuple, half: str | None = None) -> None:
        fields = {**(row[6] if len(row) > 6 else {}), **more}
        if half is not None:
            # the two halves of one Until share this tag (paired in :func:`decompose`)
            fields["until_pair"] = f"{idx}:{more.get('key', '')}"
        if half is not None and "name" in fields:
            fields["name"] = f"{fields['name']}_{half}"
            fields["key"] = f"{fields['key']}_{half}"
        out.append(row[:6] + ((fields,) if fields else ()))

    if isinstance(node, Eventually) and _has_temporal(node.operand):
        add(ev, _reach_stay(node, idx, text))
    elif isinstance(node, Always) and isinstance(node.operand, Eventually):
        add(ev, _recurrence(node, idx, text))
    elif isinstance(node, Eventually):
        add(ev, (node, node.a, node.b, _psi_parts(node.operand, text), "eventually", idx))
    elif isinstance(node, Always):
        add(al, (node, node.a, node.b, _psi_parts(node.operand, text), "always", idx))
    elif isinstance(node, Until):
        left_row, right_row = _until_rows(node, idx, until, text)
        add(al, left_row, "G")
        add(ev, right_row, "F")
    elif isinstance(node, Not) and isinstance(node.operand, Until):
        raise _fail(
            node,
            "a negated Until has no dual in this grammar (there is no Release operator)",
            "write the property it stands for with F and G, e.g. !(p U[a,b] q) holds"
            " when G[0,b] !q does",
            text,
        )
    elif isinstance(node, Predicate | TrueF | Not) or is_boolean(node):
        raise _fail(
            node,
            "a predicate outside any temporal operator constrains only t = 0",
            f"write `G[0, 0] ({node})` if that is meant, or put it under F or G",
            text,
        )
    elif isinstance(node, Or | Implies):
        # only reached inside a branch of a choice (top-level disjunctions are choices)
        raise _fail(
            node,
            "a disjunction (or implication) of temporal formulas inside a branch of a choice"
            " is a nested choice, which is not decided at run time (only one level of"
            " choice between tasks; F[a,b] p | F[a,b] q with one interval is F[a,b] (p | q))",
            "distribute the conjunction over the inner disjunction by hand, e.g."
            " (A & (B | C)) | D is (A & B) | (A & C) | D, or use the MILP baseline",
            text,
        )
    else:
        raise _fail(node, f"unsupported node {type(node).__name__}", "rewrite it", text)


def _choice(node: Or, idx: int, until: str, text: str | None, ev: list, al: list) -> Choice:
    """A disjunction of task conjunctions: every branch decomposed with the rules above, its
    tasks tagged with ``choice = idx`` and ``branch_of = j`` (decided at run time by
    :mod:`stlcontrol.control.supervisor.choices`)."""
    for j, branch in enumerate(node.operands):
        parts = conjuncts(branch)
        for i, part in enumerate(parts, 1):
            if isinstance(part, Or | Implies) and not is_boolean(part):
                raise _fail(
                    part,
                    "a choice inside a branch of a choice (nested choice) is not decided at"
                    " run time: only one level of choice between tasks is supported",
                    "distribute by hand, e.g. (A & (B | C)) | D is (A & B) | (A & C) | D,"
                    " or use the MILP baseline",
                    text,
                )
            key = f"{idx}b{j}" + (f"_{i}" if len(parts) > 1 else "")
            prefix = ("U" if isinstance(part, Until) else
                      "G" if isinstance(part, Always) and not isinstance(part.operand,
                                                                           Eventually)
                      else "F")
            label = part.label if not isinstance(part, Until) else None
            extra = {"choice": idx, "branch_of": j, "key": key,
                     "name": label or f"{prefix}{key}"}
            if isinstance(part, Until):
                extra["name"] = part.label or f"U{key}"
            _conjunct_tasks(part, idx, until, text, ev, al, extra)
    return Choice(idx, len(node.operands), node)


def _until_rows(node: Until, idx: int, until: str, text: str | None) -> tuple[tuple, tuple]:
    """The two task rows of ``left U[a,b] right`` (module doc, "Until rewriting").

    Operands (``t'`` is the time the right operand holds, in ``[a, b]``):

    * ``right = psi``: ``F[a, b] psi``;
    * ``right = F[c,d] psi``: ``F[a+c, b+d] psi`` (psi met at ``t''`` in that window gives a
      ``t'`` in ``[max(a, t''-d), min(b, t''-c)]``, not after ``t''``);
    * ``right = G[c,d] psi``: reach and stay, window ``[a+c, b+c]``, dwell ``d-c`` (the
      commitment at ``t*`` gives ``t' = t* - c``);
    * ``left = psi``: ``G[0, b] psi`` (paper's Until: ``G[a, b]``), origin ``until``: released
      at run time once the right half is met (it has held up to ``t' <=`` that time);
    * ``left = G[c,d] psi``: ``G[c, b+d] psi`` (paper's: ``G[a+c, b+d]``), origin ``always``:
      psi is needed up to ``t' + d``, so it is never released early (the static rewrite).
    """
    a, b = node.a, node.b
    left, right = node.left, node.right
    start = 0.0 if until == "standard" else a
    if is_boolean(left):
        left_row = (node, start, b, _psi_parts(left, text), "until", idx)
    elif isinstance(left, Always) and is_boolean(left.operand):
        left_row = (node, start + left.a, b + left.b, _psi_parts(left.operand, text),
                    "always", idx)
    else:
        raise _until_fail(node, left, "left", text)
    if is_boolean(right):
        right_row: tuple = (node, a, b, _psi_parts(right, text), "until", idx)
    elif isinstance(right, Eventually) and is_boolean(right.operand):
        right_row = (node, a + right.a, b + right.b, _psi_parts(right.operand, text),
                     "until", idx)
    elif isinstance(right, Always) and is_boolean(right.operand):
        right_row = (node, a + right.a, b + right.a, _psi_parts(right.operand, text),
                     "until", idx, {"dwell": right.b - right.a})
    else:
        raise _until_fail(node, right, "right", text)
    return left_row, right_row


def _until_fail(node: Until, operand: Formula, side: str, text: str | None) -> FragmentError:
    """The refusal of an Until operand outside :func:`_until_rows`' patterns."""
    allowed = ("a Boolean formula or G[c,d] psi" if side == "left" else
               "a Boolean formula, F[c,d] psi or G[c,d] psi")
    bad = operand
    if isinstance(operand, Eventually | Always) and is_boolean(operand.operand):
        why = ("F[c,d] psi on the left of an Until must hold at every time before t' (a"
               " recurrence that ends when the right operand holds), which no task expresses")
    elif isinstance(operand, Eventually | Always):
        bad = next(n for n in operand.operand.walk()
                   if isinstance(n, Eventually | Always | Until))
        why = "a temporal operator nested inside the F or G of an Until operand"
    elif isinstance(operand, Until) or (isinstance(operand, Not)
                                        and isinstance(operand.operand, Until)):
        why = "an Until inside an Until operand"
    else:
        why = ("a Boolean combination of temporal formulas in an Until operand needs one time"
               " t' shared by all of them")
    return _fail(
        bad,
        f"{why}; the {side} operand of an Until must be {allowed}, psi Boolean",
        "write a stronger formula by hand (p U[a,b] (F[c,d] q & F[c,d] r) is implied by"
        " G[0,b] p & F[a+c,b+d] (q & r)), or use the MILP baseline",
        text,
    )


def _has_temporal(node: Formula) -> bool:
    return any(isinstance(n, Eventually | Always | Until) for n in node.walk())


def _reach_stay(node: Eventually, idx: int, text: str | None) -> tuple:
    """``F[a,b] G[c,d] p`` or ``F[a,b] (G[c,d] p1 | ... | G[c,d] pk)`` (one [c, d])."""
    body = node.operand
    stays: tuple[Any, ...] = body.operands if isinstance(body, Or) else (body,)
    if not all(isinstance(g, Always) for g in stays):
        bad = next(g for g in stays if not isinstance(g, Always))
        raise _fail(bad if _has_temporal(bad) else node,
                    "inside F, only G[c,d] p (reach and stay) or a disjunction of such with"
                    " one interval is decided at run time",
                    "write F[a,b] G[c,d] p, or F[a,b] (G[c,d] p | G[c,d] q), or use the MILP"
                    " baseline", text)
    c, d = stays[0].a, stays[0].b
    if any((g.a, g.b) != (c, d) for g in stays):
        raise _fail(node, "the branches of a reach-and-stay choice have different dwell"
                    " intervals", "give every G[c,d] branch the same interval", text)
    branches = tuple(_psi_parts(g.operand, text) for g in stays)
    if len(branches) == 1:
        preds = branches[0]
        branches = ()
    else:
        preds = (Or(tuple(b[0] if len(b) == 1 else And(b) for b in branches)),)
    return (node, node.a + c, node.b + c, preds, "reach_stay", idx,
            {"dwell": d - c, "branches": branches})


def _recurrence(node: Always, idx: int, text: str | None) -> tuple:
    """``G[a,b] F[c,d] p``: a chain of Eventually tasks (needs d > c)."""
    inner: Any = node.operand
    if inner.b <= inner.a:
        raise _fail(node, "G[a,b] F[c,c] p asks p at every time (the recurrence has no slack)",
                    "write G[a+c, b+c] p instead", text)
    preds = _psi_parts(inner.operand, text)
    return (node, node.a + inner.a, node.a + inner.b, preds, "recurrence", idx,
            {"recur": (inner.a, inner.b, node.b)})


def _name(node: Formula, operand: Formula, prefix: str, index: int) -> str:
    """A readable task name: the let label of the task's own sub-formula when there is one."""
    if isinstance(node, Until):
        # Both halves come from one node: prefer the operand's label so the names differ.
        if operand.label:
            return operand.label
        if node.label:
            return f"{node.label}_{prefix}"
        return f"U{index}_{prefix}"
    return node.label or operand.label or f"{prefix}{index}"


def decompose(phi: Formula | str, until: str = "standard") -> Decomposition:
    """Decompose a formula of the fragment into Eventually and Always tasks.

    Parameters
    ----------
    phi : Formula or str
        The formula, or its text (then errors show a caret under the offending part).
    until : {"standard", "paper"}
        Which Until semantics the rewriting must be sound for. ``standard`` (default) gives
        ``G[0,b] psi1 & F[a,b] psi2``; ``paper`` gives the paper's ``G[a,b] psi1 & F[a,b] psi2``.

    Returns
    -------
    Decomposition

    Raises
    ------
    FragmentError
        If a sub-formula is outside the fragment; the message names it and says why.
    """
    text = None
    if isinstance(phi, str):
        from .parser import parse

        text = phi
        phi = parse(phi)
    if not isinstance(phi, Formula):
        raise STLTypeError(
            f"decompose() needs a formula or its text, got {type(phi).__name__}: {phi!r}"
        )
    ev, al, choices = _decompose_conjuncts(phi, until, text)
    eventually = []
    pairs: list[str | None] = []
    # Generated names carry the position of the top-level conjunct (F1, G2, U3_F, U3_G);
    # a task of branch j of the choice at conjunct i is F<i>b<j> (F<i>b<j>_<k>: k-th conjunct).
    for node, a, b, preds, origin, i, *extra in ev:
        operand = node.right if isinstance(node, Until) else node.operand
        fields = _task_fields(extra)
        pairs.append(fields.pop("until_pair", None))
        name = fields.pop("name", None) or _name(node, operand, "F", i)
        eventually.append(Task("eventually", a, b, preds, name, origin, node, **fields))
    always = []
    for node, a, b, preds, origin, i, *extra in al:
        operand = node.left if isinstance(node, Until) else node.operand
        fields = _task_fields(extra)
        pairs.append(fields.pop("until_pair", None))
        name = fields.pop("name", None) or _name(node, operand, "G", i)
        always.append(Task("always", a, b, preds, name, origin, node, **fields))
    eventually, always = _unique_names(eventually, always, ev, al)
    eventually, always = _until_partners(eventually, always, pairs)
    return Decomposition(tuple(eventually), tuple(always), until, phi, choices)


def _until_partners(eventually, always, pairs):
    """Set ``partner`` on the two halves of every Until (``pairs``: each task's Until tag, in
    the order eventually + always; None for a task of no Until)."""
    from dataclasses import replace

    tasks = list(eventually) + list(always)
    names: dict[str, list[str]] = {}
    for task, tag in zip(tasks, pairs, strict=True):
        if tag is not None:
            names.setdefault(tag, []).append(task.name)
    out = []
    for task, tag in zip(tasks, pairs, strict=True):
        other = [n for n in names.get(tag, []) if n != task.name] if tag is not None else []
        out.append(replace(task, partner=other[0]) if other else task)
    return tuple(out[:len(eventually)]), tuple(out[len(eventually):])


def _task_fields(extra: list) -> dict:
    """Task keyword fields of a task tuple's optional last element (``key`` dropped)."""
    fields = dict(extra[0]) if extra else {}
    fields.pop("key", None)
    return fields


def _unique_names(eventually, always, ev, al):
    """Suffix ``#k`` (k: the top-level conjunct) to names that two tasks share, so that
    metrics keyed by task name never merge two tasks (``let R = ...; F[0,2] R & F[5,6] R``)."""
    from collections import Counter
    from dataclasses import replace

    counts = Counter(t.name for t in eventually + always)

    def fix(tasks, raw):
        return [replace(t, name=f"{t.name}#{_key(r)}") if counts[t.name] > 1 else t
                for t, r in zip(tasks, raw, strict=True)]

    def _key(row) -> str:
        return str(row[6].get("key", row[5])) if len(row) > 6 else str(row[5])

    return fix(eventually, ev), fix(always, al)
