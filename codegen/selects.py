"""The bodies of the SX functions written again, each ``if_else`` as one C select (``make codegen``).

CasADi's SX has no select: ``if_else(c, a, b)`` is ``if_else_zero(c, a) + if_else_zero(!c, b)``,
which its C code writes as ``t=(c?a:0); c=(!c); u=(c?b:0); r=(t+u);``. GCC turns that into
branches on a double's truth and additions with zero, and the controller makes about sixty such
choices (the limits, the filter's switch, the trust in the estimate: docs/performance.md). Here
the same instruction list (``Function.instruction_*``) is written out again, one C variable per
instruction, and each sum of two ``if_else_zero`` under opposite conditions becomes
``r=((x<y)?a:b);``, its comparison tested where it is made: a comparison and a blend. Every other
instruction is printed as CasADi prints it, so the arithmetic is the same operation for
operation. The result differs from CasADi's at a select in one case only: a chosen value of -0
stays -0, where CasADi's sum makes it +0 (``tests/test_kernels.py`` runs both builds).

The MX plant step is left as CasADi writes it; the SX stages it calls are written again.
"""

from __future__ import annotations

import re

import casadi as ca

# each operation as CasADi's C code generator prints it (casadi/core/calculus.hpp)
BINARY = {
    ca.OP_ADD: "({0}+{1})",
    ca.OP_SUB: "({0}-{1})",
    ca.OP_MUL: "({0}*{1})",
    ca.OP_DIV: "({0}/{1})",
    ca.OP_LT: "({0}<{1})",
    ca.OP_LE: "({0}<={1})",
    ca.OP_EQ: "({0}=={1})",
    ca.OP_NE: "({0}!={1})",
    ca.OP_AND: "({0}&&{1})",
    ca.OP_OR: "({0}||{1})",
    ca.OP_IF_ELSE_ZERO: "({0}?{1}:0)",
    ca.OP_FMAX: "casadi_fmax({0},{1})",
    ca.OP_FMIN: "casadi_fmin({0},{1})",
    ca.OP_ATAN2: "atan2({0},{1})",  # a mechanism's closed-form joint angles (codegen/mechanism.py)
}
UNARY = {
    ca.OP_NEG: "(-{0})",
    ca.OP_SQ: "casadi_sq({0})",
    ca.OP_TWICE: "(2.*{0})",
    ca.OP_SQRT: "sqrt({0})",
    ca.OP_FABS: "casadi_fabs({0})",
    ca.OP_FLOOR: "floor({0})",
    ca.OP_INV: "(1./{0})",  # in the Jacobian kernels (derivatives of divisions and square roots)
    ca.OP_TANH: "tanh({0})",
    ca.OP_NOT: "(!{0})",
    ca.OP_ASSIGN: "{0}",
}


def constant(value: float) -> str:
    """A double as CasADi prints it: 17 significant digits, which C reads back exactly."""
    if value != value:
        return "casadi_nan"
    if value in (float("inf"), float("-inf")):
        return "casadi_inf" if value > 0 else "-casadi_inf"
    return f"{value:.16e}"


def body(f: ca.Function) -> list[str]:
    """The statements of SX function ``f``: one variable ``vK`` per instruction K, choices as selects.

    The sums of choices no longer read their ``if_else_zero`` terms, and what only they read is
    left out (CasADi's own output has no dead code either, and GCC would warn of it).
    """
    last: dict[int, int] = {}  # CasADi's work variable -> the instruction that last wrote it
    op: dict[int, int] = {}  # instruction -> its operation
    args: dict[int, tuple[int, ...]] = {}  # instruction -> the instructions it reads
    statements: list[tuple[int | None, str, tuple[int, ...]]] = []  # (defined, C, read)
    for k in range(f.n_instructions()):
        code, inputs, outputs = f.instruction_id(k), f.instruction_input(k), f.instruction_output(k)
        if code == ca.OP_OUTPUT:
            value = last[inputs[0]]
            statements.append((None, f"if (res[{outputs[0]}]!=0) res[{outputs[0]}][{outputs[1]}]=v{value};", (value,)))
            continue
        ins = tuple(last[i] for i in inputs) if code not in (ca.OP_INPUT, ca.OP_CONST) else ()
        op[k], args[k] = code, ins
        if code == ca.OP_INPUT:
            text, read = f"arg[{inputs[0]}]? arg[{inputs[0]}][{inputs[1]}] : 0", ins
        elif code == ca.OP_CONST:
            text, read = constant(f.instruction_constant(k)), ins
        elif (chosen := _select(ins, op, args) if code == ca.OP_ADD else None) is not None:
            condition, a, b = chosen
            test, tested = _condition(condition, op, args)
            text, read = f"({test}?v{a}:v{b})", (*tested, a, b)
        elif code == ca.OP_IF_ELSE_ZERO:
            test, tested = _condition(ins[0], op, args)
            text, read = f"({test}?v{ins[1]}:0)", (*tested, ins[1])
        else:
            template = BINARY.get(code) or UNARY.get(code)
            if template is None:
                raise ValueError(f"{f.name()}: operation {code} has no C form here (codegen/selects.py)")
            text, read = template.format(*(f"v{i}" for i in ins)), ins
        last[outputs[0]] = k
        statements.append((k, f"v{k}={text};", read))
    live: set[int] = set()
    kept = []
    for defined, text, read in reversed(statements):
        if defined is None or defined in live:
            live.update(read)
            kept.append((defined, text, read))
    kept.reverse()
    names = [f"v{k}" for k, _, _ in kept if k is not None]
    declarations = [f"  casadi_real {', '.join(names[j : j + 12])};" for j in range(0, len(names), 12)]
    return declarations + [f"  {text}" for _, text, _ in kept]


def _select(ins: tuple[int, ...], op: dict[int, int], args: dict[int, tuple[int, ...]]) -> tuple[int, int, int] | None:
    """(c, a, b) where ``ins`` are if_else_zero(c, a) and if_else_zero(!c, b), in either order."""
    first, second = ins
    if op.get(first) != ca.OP_IF_ELSE_ZERO or op.get(second) != ca.OP_IF_ELSE_ZERO:
        return None
    (c, a), (d, b) = args[first], args[second]
    if op.get(d) == ca.OP_NOT and args[d] == (c,):
        return c, a, b
    if op.get(c) == ca.OP_NOT and args[c] == (d,):
        return d, b, a
    return None


COMPARISONS = {ca.OP_LT: "<", ca.OP_LE: "<=", ca.OP_EQ: "==", ca.OP_NE: "!="}


def _condition(c: int, op: dict[int, int], args: dict[int, tuple[int, ...]]) -> tuple[str, tuple[int, ...]]:
    """The C test of a choice on value ``c``, and the values it reads.

    A comparison is tested where it is made, ``(x<y)``, not as the double 0 or 1 it gives: GCC
    then compares and blends, where a double's truth (NaN is true) costs it a branch or two.
    """
    if op.get(c) in COMPARISONS:
        x, y = args[c]
        return f"(v{x}{COMPARISONS[op[c]]}v{y})", (x, y)
    return f"v{c}", (c,)


FUNCTION = re.compile(
    r"(static int (casadi_f\d+)\(const casadi_real\*\* arg, casadi_real\*\* res, casadi_int\* iw, casadi_real\* w, "
    r"int mem\) \{\n)(.*?)(  return 0;\n\}\n)",
    re.S,
)


def splice(source: str, kernels: list[ca.Function], options: dict[str, str]) -> str:
    """CasADi's C file with the bodies of its SX functions replaced by ``body``'s.

    Those are the SX kernels and the SX functions the MX kernels call (the plant step's stages).
    Each is found by its body as CasADi writes it alone (``options`` as for the whole file), so
    that no function is rewritten with another's statements; one that is not found is an error.
    """
    functions: dict[str, ca.Function] = {}  # CasADi's body of each SX function -> the function
    for f in _sx_functions(kernels):
        generator = ca.CodeGenerator("one.c", options)
        generator.add(f)
        alone = FUNCTION.findall(generator.dump())
        if len(alone) != 1:
            raise ValueError(f"codegen/selects.py: CasADi wrote {len(alone)} functions for {f.name()}, not one")
        functions[alone[0][2]] = f
    done = set()

    def rewrite(match: re.Match[str]) -> str:
        f = functions.get(match[3])
        if f is None:
            return match[0]
        done.add(match[3])
        return match[1] + "\n".join(body(f)) + "\n" + match[4]

    out = FUNCTION.sub(rewrite, source)
    missing = sorted(f.name() for text, f in functions.items() if text not in done)
    if missing:
        raise ValueError(f"codegen/selects.py: CasADi's C file changed shape; no body found for {', '.join(missing)}")
    return out


def _sx_functions(kernels: list[ca.Function]) -> list[ca.Function]:
    """The SX functions among ``kernels`` and among the functions the MX ones call, each once."""
    found: dict[str, ca.Function] = {}
    todo = list(kernels)
    while todo:
        f = todo.pop()
        if f.is_a("SXFunction"):
            if f.name() in found and str(found[f.name()].serialize()) != str(f.serialize()):
                raise ValueError(f"codegen/selects.py: two different SX functions are named {f.name()}")
            found[f.name()] = f
            continue
        calls = (f.instruction_MX(k) for k in range(f.n_instructions()))
        todo += [call.which_function() for call in calls if call.is_call()]
    return list(found.values())
