"""The readable derivation: Lagrange's equations in SymPy from the same geometry.

    d/dt ∂T/∂ẋ − ∂T/∂x + ∂U/∂x = Q   ⇒   M ẍ + V + G = Q,

with M = ∂²T/∂ẋ², V = (∂(M ẋ)/∂x) ẋ − ∂T/∂x and G = ∂U/∂x. ``docs/model.md`` prints
these matrices; the tests lambdify them as the third reference beside the interpreted
and the compiled CasADi kernels.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import sympy as sp

from model.geometry import SYMPY, Parameters, Pose, bodies, friction, kinetic_energy, potential_energy


@dataclass(frozen=True)
class Derivation:
    """Symbols and matrices of one level of modelling."""

    x: sp.Matrix
    xd: sp.Matrix
    P: Parameters
    T: sp.Expr
    U: sp.Expr
    M: sp.Matrix
    V: sp.Matrix
    G: sp.Matrix
    F: sp.Matrix
    l: sp.Matrix
    J: sp.Matrix


def coordinates() -> tuple[sp.Matrix, sp.Matrix]:
    """The generalized coordinates x = [z, φ, θ] and their rates as SymPy symbols."""
    z, phi, theta = sp.symbols("z phi theta", real=True)
    zd, phid, thetad = sp.symbols(r"\dot{z} \dot{\phi} \dot{\theta}", real=True)
    return sp.Matrix([z, phi, theta]), sp.Matrix([zd, phid, thetad])


@functools.cache
def derive(*, rotors: bool = False, legs: bool = False) -> Derivation:
    """Lagrange's equations of the controller model, with motors, or of the complete plant."""
    x, xd = coordinates()
    P = Parameters.sympy()
    T = kinetic_energy(bodies(x, xd, P, SYMPY, rotors=rotors, legs=legs))
    U = potential_energy(x, P, SYMPY, legs=legs)
    M = sp.hessian(T, list(xd))
    V = (M @ xd).jacobian(x) @ xd - sp.Matrix([T]).jacobian(x).T
    G = sp.Matrix([U]).jacobian(x).T
    pose = Pose(x, P, SYMPY)
    return Derivation(
        x=x,
        xd=xd,
        P=P,
        T=T,
        U=U,
        M=M,
        V=V,
        G=G,
        F=friction(x, xd, P, SYMPY, rotors=rotors),
        l=pose.leg_lengths(),
        J=pose.jacobian(),
    )


def lambdify(derivation: Derivation, *exprs: sp.Matrix):
    """NumPy functions f(x, xd, p) of the given matrices, p the flat parameter vector."""
    args = [*derivation.x, *derivation.xd, *derivation.P.flat()]
    fn = sp.lambdify(args, list(exprs), modules="numpy", cse=True)

    def evaluate(x, xd, p):
        import numpy as np

        return [np.asarray(v, dtype=float).reshape(e.shape) for v, e in zip(fn(*x, *xd, *p), exprs)]

    return evaluate
