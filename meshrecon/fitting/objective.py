"""The objective of a fit: blocks chained into vertices and points, a sum of terms, one pull-back.

Every term reads named quantities of the current state and returns ``value, cotangents``
(a dict from the names it read to the gradients of its value with respect to them):

* ``"V"`` the vertices, ``"P"`` the sample points (from the blocks),
* a block's name (``"modes"``, ``"shifts"``, ...) for its own slice of ``x`` (priors).

:class:`Objective` evaluates, for an optimisation vector ``x``, every block in the dependency order of
what it declares it ``reads`` and ``writes`` (:func:`chain_order`; a fit's blocks give)

    Y = modes(x_modes);  Y = base(x_base, Y);  V = pose(x_pose, Y)  (or V = vertices(x_vertices));  P = shifts(x_shifts)
    f = sum_terms term(V, P, x_blocks)

and assembles the gradient by the chain rule, by hand, in one place (:meth:`Objective.gradient`): the
blocks in reverse order, each pulling back the cotangent of what it wrote to its own slice and to
what it read,

    g_pose, dY = pose.pullback(x_pose, Y, df/dV);   g_base, dY = base.pullback(x_base, Y, dY)
    g_modes = modes.pullback(x_modes, dY) + df/dx_modes
    g_shifts = shifts.pullback(x_shifts, df/dP) + df/dx_shifts

A new block is added by declaring ``name``, ``reads``, ``writes`` and its forward and pull-back
(:meth:`Objective.of_blocks`); a new term by reading named quantities and returning their cotangents
(the terms of a fit and where they apply: :mod:`meshrecon.fitting.terms`).

Constraints have the same shape and the sign convention of the optimiser adapter:
``c(x) <= 0`` is feasible (:class:`meshrecon.fitting.optimize.Constraint`).
"""

from __future__ import annotations

import numpy as np

__all__ = ["Objective", "chain_order"]


def chain_order(blocks) -> list:
    """``blocks`` in the dependency order of what they read and write (stable otherwise).

    For every named quantity, its producer (a block writing it from something else, or from nothing)
    runs first, then the blocks that rewrite it in place (reading and writing the same name, e.g. the
    basal rim's block on ``Y``) in the order given, then the blocks that read it to write something
    else. Pull-backs run in the reverse order.

    Raises
    ------
    ValueError
        If a block reads a quantity no block writes, two blocks produce the same quantity, or the
        declarations form a cycle.
    """
    blocks = [b for b in blocks if b is not None]
    producers = {}
    for b in blocks:
        if b.reads != b.writes:
            if b.writes in producers:
                raise ValueError(f"blocks {producers[b.writes].name!r} and {b.name!r} both produce {b.writes!r}")
            producers[b.writes] = b
    after = {id(b): set() for b in blocks}  # id(b) -> ids of the blocks that must run before b
    for b in blocks:
        if b.reads is None:
            continue
        if b.reads not in producers:
            raise ValueError(f"block {b.name!r} reads {b.reads!r}, which no block writes")
        after[id(b)].add(id(producers[b.reads]))
        rewriters = [r for r in blocks if r.reads == r.writes == b.reads]
        if b.reads == b.writes:  # a rewriter: after the producer and the rewriters given before it
            after[id(b)] |= {id(r) for r in rewriters[:rewriters.index(b)]}
        else:  # a reader: after every rewrite
            after[id(b)] |= {id(r) for r in rewriters}
    out, done = [], set()
    while len(out) < len(blocks):
        ready = [b for b in blocks if id(b) not in done and after[id(b)] <= done]
        if not ready:
            raise ValueError("blocks: their reads and writes form a cycle: "
                             + ", ".join(b.name for b in blocks if id(b) not in done))
        out.append(ready[0])
        done.add(id(ready[0]))
    return out


class Objective:
    """``f(x), df/dx`` of blocks and terms (see the module notes); what the optimiser sees.

    The blocks run in the dependency order of their ``reads`` / ``writes`` (:func:`chain_order`),
    each writing a named quantity (``Y``, ``V``, ``P``, ...) of the state the terms read, and pull
    cotangents back in the reverse order: nothing here knows which blocks a fit has.

    Parameters
    ----------
    shape : ModesBlock or VerticesBlock
        Produces ``Y`` (modes: then ``pose`` is required) or ``V`` (vertices).
    pose : PoseBlock or None
    terms : sequence of terms
    shifts : ShiftsBlock or None
        Moves the sample points (then the data term reads ``P``).
    base : BaseBlock or None
        Tilts and lifts the basal rim of ``Y`` (with ``pose`` only).
    """

    def __init__(self, shape, pose, terms, shifts=None, base=None):
        self._setup([shape, base if pose is not None else None, pose, shifts], terms)

    @classmethod
    def of_blocks(cls, blocks, terms) -> "Objective":
        """The objective of any blocks that declare ``name``, ``reads``, ``writes``, ``free``, ``size``,
        ``x0``, ``forward``, ``pullback`` and ``update`` (:mod:`meshrecon.fitting.blocks`)."""
        obj = cls.__new__(cls)
        obj._setup(blocks, terms)
        return obj

    def _setup(self, blocks, terms):
        self.terms = list(terms)
        self.blocks = chain_order(blocks)
        self.named = {b.name: b for b in self.blocks}
        self.slices, k = {}, 0
        for b in self.blocks:
            if b.free:
                self.slices[b.name] = slice(k, k + b.size)
                k += b.size
        self.size = k
        # what varies with x: the outputs of free blocks and of the blocks downstream of them
        self._varies = {}
        varying = set()
        for b in self.blocks:
            self._varies[b.name] = b.free or (b.reads in varying)
            if self._varies[b.name]:
                varying.add(b.writes)
        self.varying = frozenset(varying)

    @property
    def shifts(self):
        """The slice-shift block, or None (what the cycle's shared shifts map across frames)."""
        return self.named.get("shifts")

    def x0(self) -> np.ndarray:
        return np.concatenate([b.x0() for b in self.blocks if b.free] or [np.zeros(0)])

    def part(self, x, block) -> np.ndarray:
        """The slice of ``x`` that ``block`` owns (empty if it is not free)."""
        sl = self.slices.get(block.name)
        return x[sl] if sl is not None else np.zeros(0)

    def state(self, x) -> dict:
        """Every named quantity at ``x``: each block's output (``Y``, ``V``, ``P``, ...) and its slice of ``x``;
        ``inputs`` holds what each block read (its pull-back needs it)."""
        s = {b.name: self.part(x, b) for b in self.blocks}
        inputs = {}
        for b in self.blocks:
            inputs[b.name] = s[b.reads] if b.reads is not None else None
            s[b.writes] = b.forward(s[b.name], inputs[b.name])
        s["inputs"] = inputs
        s["varying"] = set(self.varying)
        return s

    def _sum(self, terms, s):
        value, cot = 0.0, {}
        for term in terms:
            v, c = term(s)
            value += v
            for name, g in c.items():
                cot[name] = cot[name] + g if name in cot else g
        return value, cot

    def gradient(self, x, s, cot) -> np.ndarray:
        """Pull the cotangents ``cot`` of the named quantities back to ``x`` (the chain rule): through the
        blocks in reverse order, each consuming the cotangent of what it wrote and adding to that of what
        it read; then the terms on a block's own slice (priors)."""
        g = np.zeros(self.size)
        cot = dict(cot)
        for b in reversed(self.blocks):
            G = cot.pop(b.writes, None)
            if G is None or not self._varies[b.name]:
                continue  # nothing reaches it, or nothing upstream of it is free
            g_b, G_in = b.pullback(s[b.name], s["inputs"][b.name], G)
            if b.free:
                g[self.slices[b.name]] += g_b
            if b.reads is not None:
                cot[b.reads] = cot[b.reads] + G_in if b.reads in cot else G_in
        for b in self.blocks:  # terms on a block's own parameters (priors)
            if b.free and b.name in cot:
                g[self.slices[b.name]] += cot[b.name]
        return g

    def evaluate(self, x):
        """``(value, state, cotangents)`` at ``x``: the forward half of :meth:`__call__`, for callers that
        add cotangents of their own (terms coupling several objectives) before :meth:`gradient`."""
        s = self.state(x)
        value, cot = self._sum(self.terms, s)
        return value, s, cot

    def __call__(self, x):
        value, s, cot = self.evaluate(x)
        return value, self.gradient(x, s, cot)

    def constraint(self, term):
        """``c(x), dc/dx`` of a constraint term, for :class:`meshrecon.fitting.optimize.Constraint`."""

        def c(x):
            s = self.state(x)
            value, cot = self._sum([term], s)
            return value, self.gradient(x, s, cot)

        return c

    def update(self, x) -> None:
        """Store the blocks' values at ``x`` (the start of the next stage)."""
        for b in self.blocks:
            if b.free:
                b.update(self.part(x, b))
