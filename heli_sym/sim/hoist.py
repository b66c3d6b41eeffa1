"""Hoist the part of an SX Function that depends only on its per-run inputs.

A closed-loop step reads its gains and Delta every step, but some of its
operations use nothing else (``L ** (1/3)`` of an observer's Lipschitz gain,
products of gains): they give the same number every step.  :func:`split_constant`
cuts the step's expression graph at those operations into

* ``pre(constant inputs) -> q``: every maximal subexpression that depends on the
  constant inputs only (and is not one of them or a literal), once per chunk, and
* ``core(inputs..., q) -> outputs``: the step with those subexpressions read from
  ``q``.

Every operation is the same IEEE operation on the same operands as in the step, so
``core(inputs, pre(constants))`` is bitwise equal to ``step(inputs)``.
"""

from __future__ import annotations

import casadi as ca

__all__ = ["split_constant"]

_LEAF, _CONSTANT, _VARYING = 0, 1, 2


def _classify(outs: list[ca.SX], constant_symbols: set[int]) -> tuple[dict[int, int], dict[int, ca.SX], list[int]]:
    """Kind of every node reachable from ``outs`` (literal, constant-input-only, varying) and a topological order."""
    kind: dict[int, int] = {}
    node: dict[int, ca.SX] = {}
    order: list[int] = []
    stack = [o[j] for o in outs for j in range(o.numel())]
    while stack:
        e = stack[-1]
        h = e.element_hash()
        if h in kind:
            stack.pop()
            continue
        if e.is_symbolic() or e.is_constant():
            kind[h] = _LEAF if e.is_constant() else (_CONSTANT if h in constant_symbols else _VARYING)
        else:
            deps = [e.dep(i) for i in range(e.n_dep())]
            todo = [d for d in deps if d.element_hash() not in kind]
            if todo:
                stack.extend(todo)
                continue
            kind[h] = max(kind[d.element_hash()] for d in deps)
        node[h] = e
        order.append(h)
        stack.pop()
    return kind, node, order


def split_constant(fn: ca.Function, constant: tuple[int, ...], name: str | None = None
                   ) -> tuple[ca.Function, ca.Function]:
    """``fn`` cut into ``pre`` (its constant-only part) and ``core`` (the rest); see module docstring.

    Parameters
    ----------
    fn : casadi.Function
        An SX Function with dense inputs and outputs.
    constant : tuple of int
        Indices of the inputs that do not change between the calls (gains, Delta).
    name : str, optional
        Base name of the two Functions (``<name>_pre``, ``<name>_core``); default ``fn``'s name.

    Returns
    -------
    tuple of casadi.Function
        ``pre(constant inputs) -> q`` and ``core(fn's inputs..., q) -> fn's outputs``, with
        ``core(*args, pre(*constant args))`` bitwise equal to ``fn(*args)`` (also when
        nothing is hoisted: ``q`` then has no entries).
    """
    base = name or fn.name()
    ins = [fn.sx_in(i) for i in range(fn.n_in())]
    outs = fn.call(ins)
    constant_symbols = {ins[i][j].element_hash() for i in constant for j in range(ins[i].numel())}
    kind, node, order = _classify(outs, constant_symbols)
    if any(node[h].n_dep() > 2 for h in order):  # a call node: nothing this rebuild can copy, hoist nothing
        kind = {h: _VARYING if k == _CONSTANT else k for h, k in kind.items()}
    hoisted: list[int] = []  # constant-only operations read by a varying one or an output
    seen: set[int] = set()

    def take(h: int) -> None:
        if kind[h] == _CONSTANT and not node[h].is_symbolic() and h not in seen:
            seen.add(h)
            hoisted.append(h)

    for h in order:
        e = node[h]
        if kind[h] == _VARYING and not e.is_symbolic():
            for i in range(e.n_dep()):
                take(e.dep(i).element_hash())
    for o in outs:
        for j in range(o.numel()):
            take(o[j].element_hash())
    q = ca.SX.sym("q", len(hoisted))
    new: dict[int, ca.SX] = {h: q[i] for i, h in enumerate(hoisted)}
    for h in order:  # rebuild every varying operation on the new operands (the same op, the same order)
        if h in new or kind[h] != _VARYING or node[h].is_symbolic():
            continue
        e = node[h]
        deps = [new.get(e.dep(i).element_hash(), e.dep(i)) for i in range(e.n_dep())]
        new[h] = ca.SX.unary(e.op(), deps[0]) if len(deps) == 1 else ca.SX.binary(e.op(), deps[0], deps[1])

    def rebuilt(o: ca.SX) -> ca.SX:
        return ca.vertcat(*[new.get(o[j].element_hash(), o[j]) for j in range(o.numel())]) if o.numel() else o

    pre_in = [ins[i] for i in constant]
    pre = ca.Function(f"{base}_pre", pre_in, [ca.vertcat(*[node[h] for h in hoisted]) if hoisted else ca.SX(0, 1)],
                      [fn.name_in(i) for i in constant], ["q"])
    core = ca.Function(f"{base}_core", [*ins, q], [ca.reshape(rebuilt(o), o.size1(), o.size2()) for o in outs],
                       [*fn.name_in(), "q"], fn.name_out())
    return pre, core
