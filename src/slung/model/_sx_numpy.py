"""Translate a CasADi SX function into numpy code that evaluates whole batches at once.

CasADi evaluates an SX function one point at a time; for 10^5 states that costs seconds. The
SX graph is a straight-line program over scalars, so the same program run on numpy vectors
(one element per batch member) evaluates the batch in a few numpy operations per instruction.
This keeps one symbolic definition of the model while giving the simulator vectorised speed.
Written by hand because CasADi's code generators target C, not numpy.
"""

from __future__ import annotations

from collections.abc import Callable

import casadi as ca
import numpy as np

_BINARY = {
    ca.OP_ADD: "np.add({0}, {1}, out=w{r})" ,
    ca.OP_SUB: "np.subtract({0}, {1}, out=w{r})",
    ca.OP_MUL: "np.multiply({0}, {1}, out=w{r})",
    ca.OP_DIV: "np.divide({0}, {1}, out=w{r})",
    ca.OP_POW: "np.power({0}, {1}, out=w{r})",
    ca.OP_CONSTPOW: "np.power({0}, {1}, out=w{r})",
    ca.OP_FMIN: "np.minimum({0}, {1}, out=w{r})",
    ca.OP_FMAX: "np.maximum({0}, {1}, out=w{r})",
    ca.OP_ATAN2: "np.arctan2({0}, {1}, out=w{r})",
}
_UNARY = {
    ca.OP_NEG: "np.negative({0}, out=w{r})",
    ca.OP_SQ: "np.multiply({0}, {0}, out=w{r})",
    ca.OP_TWICE: "np.add({0}, {0}, out=w{r})",
    ca.OP_SQRT: "np.sqrt({0}, out=w{r})",
    ca.OP_SIN: "np.sin({0}, out=w{r})",
    ca.OP_COS: "np.cos({0}, out=w{r})",
    ca.OP_TAN: "np.tan({0}, out=w{r})",
    ca.OP_ASIN: "np.arcsin({0}, out=w{r})",
    ca.OP_ACOS: "np.arccos({0}, out=w{r})",
    ca.OP_ATAN: "np.arctan({0}, out=w{r})",
    ca.OP_EXP: "np.exp({0}, out=w{r})",
    ca.OP_LOG: "np.log({0}, out=w{r})",
    ca.OP_FABS: "np.abs({0}, out=w{r})",
    ca.OP_SIGN: "np.sign({0}, out=w{r})",
    ca.OP_TANH: "np.tanh({0}, out=w{r})",
    ca.OP_INV: "np.divide(1.0, {0}, out=w{r})",
}


def numpy_function(fn: ca.Function) -> Callable[..., list[np.ndarray]]:
    """Compile ``fn`` (SX, dense column-vector inputs and dense outputs) into a numpy callable.

    The callable takes one array per input, shaped ``(size_in, B)`` or ``(size_in, 1)`` (broadcast
    over the batch), and returns a list with one ``(nnz_out, B)`` array per output.
    """
    if not fn.is_a("SXFunction"):
        raise TypeError("numpy_function needs an SX function")
    for i in range(fn.n_out()):
        if not fn.sparsity_out(i).is_dense():
            raise TypeError(f"output {i} of {fn.name()} is not dense")
    lines = [
        "def _evaluate(*inputs):",
        "    batch = max(a.shape[1] for a in inputs)",
        f"    outputs = [np.empty((size, batch)) for size in {[fn.nnz_out(i) for i in range(fn.n_out())]}]",
        f"    w = [np.empty(batch) for _ in range({fn.sz_w()})]",
    ]
    lines += [f"    w{k} = w[{k}]" for k in range(fn.sz_w())]
    for k in range(fn.n_instructions()):
        lines.append("    " + _statement(fn, k))
    lines.append("    return outputs")
    namespace: dict = {"np": np}
    exec(compile("\n".join(lines), f"<slung numpy {fn.name()}>", "exec"), namespace)
    return namespace["_evaluate"]


def _statement(fn: ca.Function, k: int) -> str:
    op = fn.instruction_id(k)
    args, res = fn.instruction_input(k), fn.instruction_output(k)
    if op == ca.OP_INPUT:
        return f"w{res[0]}[:] = inputs[{args[0]}][{args[1]}]"
    if op == ca.OP_OUTPUT:
        return f"outputs[{res[0]}][{res[1]}] = w{args[0]}"
    if op == ca.OP_CONST:
        return f"w{res[0]}.fill({float(fn.instruction_constant(k))!r})"
    if op == ca.OP_ASSIGN:
        return f"w{res[0]}[:] = w{args[0]}"
    operands = [f"w{a}" for a in args]
    if op in _BINARY:
        return _BINARY[op].format(*operands, r=res[0])
    if op in _UNARY:
        return _UNARY[op].format(*operands, r=res[0])
    raise NotImplementedError(f"CasADi operation {op} in {fn.name()} has no numpy translation")
