"""Explicit vector sums for the compiled kernels, written as LLVM IR (numba intrinsics).

The block-periodic track product (``track_product.periodic_sub``) sums, for one row, a dozen
stencil entries times a run of contiguous lanes (blocks, or blocks and samples). Left to the
compiler, the loop over the entries is vectorised with gathers (the reduction runs along the
entries) and the lanes stay scalar: measured 15.7 us for the 8-slab window of one sample. Here
the lanes are the vector: each entry is one broadcast, one unaligned load and one fused
multiply-add per eight lanes, the sums stay in registers over the row's entries, and each row
chunk is stored once.

``row_sum_8`` and ``row_sum_32`` do one chunk of 8 and 32 lanes. Both compute, exactly in the
order of the entries,

    f[fo + l] = sum_{q = lo}^{hi - 1} val[q] * x[xoff[q] + xbase + l]

for l below 8 or 32 (one rounding per multiply-add). No bounds are checked: the caller sizes
x and f for every lane it asks for.
"""

from __future__ import annotations

from llvmlite import ir
from numba.core import cgutils, types
from numba.extending import intrinsic

_DOUBLE = ir.DoubleType()
_I32 = ir.IntType(32)
_I64 = ir.IntType(64)
_WIDTH = 8  # doubles per vector (one 512-bit register; two 256-bit ones where that is all)


def _vector_fma(builder, vec):
    fnty = ir.FunctionType(vec, [vec, vec, vec])
    return cgutils.get_or_insert_function(builder.module, fnty, f"llvm.fma.v{vec.count}f64")


def _splat(builder, vec, value):
    one = builder.insert_element(ir.Constant(vec, ir.Undefined), value, ir.Constant(_I32, 0))
    mask = ir.Constant(ir.VectorType(_I32, vec.count), [0] * vec.count)
    return builder.shuffle_vector(one, ir.Constant(vec, ir.Undefined), mask)


def _vector_at(builder, ptr, index, vec):
    return builder.bitcast(builder.gep(ptr, [index]), vec.as_pointer())


def _row_sum_codegen(n_vectors):
    vec = ir.VectorType(_DOUBLE, _WIDTH)

    def codegen(context, builder, signature, args):
        val_t, xoff_t, _, _, x_t, _, f_t, _ = signature.args
        val, xoff, lo, hi, x, xbase, f, fo = args
        p_val, p_off, p_x, p_f = (context.make_array(t)(context, builder, a).data
                                  for t, a in ((val_t, val), (xoff_t, xoff), (x_t, x), (f_t, f)))
        fma = _vector_fma(builder, vec)
        zero = ir.Constant(vec, [0.0] * _WIDTH)
        start = builder.basic_block
        head = builder.append_basic_block("row_sum.head")
        body = builder.append_basic_block("row_sum.body")
        done = builder.append_basic_block("row_sum.done")
        builder.branch(head)

        builder.position_at_end(head)  # q and the sums carried around the loop
        q = builder.phi(_I64)
        q.add_incoming(lo, start)
        sums = []
        for _ in range(n_vectors):
            s = builder.phi(vec)
            s.add_incoming(zero, start)
            sums.append(s)
        builder.cbranch(builder.icmp_signed("<", q, hi), body, done)

        builder.position_at_end(body)  # one entry: broadcast its value, n_vectors loads + FMAs
        v = _splat(builder, vec, builder.load(builder.gep(p_val, [q])))
        base = builder.add(builder.load(builder.gep(p_off, [q])), xbase)
        for k, s in enumerate(sums):
            at = _vector_at(builder, p_x, builder.add(base, ir.Constant(_I64, _WIDTH * k)), vec)
            s.add_incoming(builder.call(fma, [v, builder.load(at, align=8), s]), body)
        q.add_incoming(builder.add(q, ir.Constant(_I64, 1)), body)
        builder.branch(head)

        builder.position_at_end(done)
        for k, s in enumerate(sums):
            at = _vector_at(builder, p_f, builder.add(fo, ir.Constant(_I64, _WIDTH * k)), vec)
            builder.store(s, at, align=8)
        return context.get_dummy_value()

    return codegen


def _row_sum(n_vectors):
    def typer(typingctx, val, xoff, lo, hi, x, xbase, f, fo):
        arrays = (val, xoff, x, f)
        if not all(isinstance(a, types.Array) and a.ndim == 1 and a.layout == "C"
                   for a in arrays):
            return None
        if val.dtype != types.float64 or x.dtype != types.float64 or \
                f.dtype != types.float64 or xoff.dtype != types.int64:
            return None
        sig = types.void(val, xoff, types.int64, types.int64, x, types.int64, f, types.int64)
        return sig, _row_sum_codegen(n_vectors)

    typer.__name__ = typer.__qualname__ = f"row_sum_{_WIDTH * n_vectors}"
    return typer


row_sum_8 = intrinsic(_row_sum(1))
row_sum_32 = intrinsic(_row_sum(4))
CHUNK = 4 * _WIDTH  # lanes of row_sum_32
LANES = _WIDTH  # lanes of row_sum_8: the lane counts the product pads to
